use std::fmt::Write;

/// Escape `&`, `<`, `>`, `"` and `'` for HTML text and attributes.
#[must_use]
pub fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            c => o.push(c),
        }
    }
    o
}

/// A self-contained HTML page built section by section.
#[derive(Debug, Clone, Default)]
pub struct HtmlReport {
    title: String,
    body: String,
}

impl HtmlReport {
    /// A page with a title.
    #[must_use]
    pub fn new(title: &str) -> Self {
        Self {
            title: title.to_string(),
            body: String::new(),
        }
    }
    /// A section heading (`level` 2 or 3).
    pub fn heading(&mut self, level: u8, text: &str) -> &mut Self {
        let l = level.clamp(1, 4);
        let _ = writeln!(self.body, "<h{l}>{}</h{l}>", escape(text));
        self
    }
    /// A paragraph of plain text.
    pub fn paragraph(&mut self, text: &str) -> &mut Self {
        let _ = writeln!(self.body, "<p>{}</p>", escape(text));
        self
    }
    /// Preformatted text (e.g. a command line).
    pub fn code(&mut self, text: &str) -> &mut Self {
        let _ = writeln!(self.body, "<pre>{}</pre>", escape(text));
        self
    }
    /// A table with a header row.
    pub fn table(&mut self, header: &[&str], rows: &[Vec<String>]) -> &mut Self {
        self.body.push_str("<table><thead><tr>");
        for h in header {
            let _ = write!(self.body, "<th>{}</th>", escape(h));
        }
        self.body.push_str("</tr></thead><tbody>\n");
        for r in rows {
            self.body.push_str("<tr>");
            for c in r {
                let _ = write!(self.body, "<td>{}</td>", escape(c));
            }
            self.body.push_str("</tr>\n");
        }
        self.body.push_str("</tbody></table>\n");
        self
    }
    /// An inline SVG figure with a caption and a link to its file.
    pub fn figure(&mut self, svg: &str, caption: &str, file: Option<&str>) -> &mut Self {
        // Drop any XML prolog; the <svg> element itself is valid inline HTML.
        let start = svg.find("<svg").unwrap_or(0);
        let _ = write!(
            self.body,
            "<figure>{}<figcaption>{}",
            &svg[start..],
            escape(caption)
        );
        if let Some(f) = file {
            let _ = write!(self.body, " (<a href=\"{0}\">{0}</a>)", escape(f));
        }
        self.body.push_str("</figcaption></figure>\n");
        self
    }
    /// The full page.
    #[must_use]
    pub fn render(&self) -> String {
        format!(
            "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
             <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
             <title>{}</title><style>{}</style></head><body><h1>{}</h1>\n{}</body></html>\n",
            escape(&self.title),
            STYLE,
            escape(&self.title),
            self.body
        )
    }
}

const STYLE: &str = "body{font-family:sans-serif;max-width:1000px;margin:2em auto;padding:0 1em;\
color:#222;line-height:1.45}table{border-collapse:collapse;margin:1em 0;font-size:.9em}\
th,td{border:1px solid #ccc;padding:.3em .6em;text-align:right}th{background:#f3f3f3}\
td:first-child,th:first-child{text-align:left}figure{margin:1.5em 0}figure svg{max-width:100%;\
height:auto}figcaption{font-size:.9em;color:#555}pre{background:#f6f6f6;padding:.6em;\
overflow-x:auto}";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn page_is_self_contained_and_escaped() {
        let mut r = HtmlReport::new("a <b> & c");
        r.heading(2, "x")
            .paragraph("1 < 2")
            .table(&["m", "v"], &[vec!["k".into(), "<1>".into()]]);
        r.figure("<?xml version=\"1.0\"?><svg></svg>", "fig", Some("f.svg"));
        let s = r.render();
        assert!(
            s.contains("a &lt;b&gt; &amp; c") && s.contains("1 &lt; 2") && s.contains("&lt;1&gt;")
        );
        assert!(!s.contains("<?xml") && s.contains("<svg></svg>"));
        assert!(!s.contains("<script") && !s.contains("http"));
    }
}
