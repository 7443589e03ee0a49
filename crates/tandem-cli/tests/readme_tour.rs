//! The README tour as a test: every `$ tandem ...` command shown in a fenced block of
//! README.md is run with the built binary, and what it prints is compared with the lines the
//! README shows under it, so the tour cannot drift from the code.
//!
//! **Parsing.** In every fenced block, a line starting with `$ ` is a command; the lines after
//! it, up to the next `$ ` line or the end of the block, are its output (stdout and stderr
//! merged in the order the program wrote them). A README output line that is exactly `...`,
//! as the last line of a command's output, means "the rest is not shown": only the lines
//! above it are compared. Blocks without a `$ ` line (outputs of live runs, error lists) are
//! not tested.
//!
//! **Running.** Each `###` section of the README gets one fresh temporary directory, holding a
//! copy of the repository's `scenarios/`, and its commands run there in README order, so a
//! command can use the files an earlier one wrote (`synth ... --out step.csv`, then
//! `identify step.csv`). Each runs as `sh -c '{ COMMAND
//! } 2>&1'` with the binary's directory first on `PATH`: shell redirections and comments work
//! as a reader's shell would do them. A command must exit 0 unless its README output has a line
//! starting with `error:`, then it must fail.
//!
//! **Normalisation** (both sides, line by line, and nothing else): trailing whitespace is
//! dropped; the temporary directory's path in the actual output is made relative; and a number
//! is replaced by `<time>` only where the text around it says it is a wall-clock time, one of
//! the contexts in [`TIMINGS`] (`200000 steps in 0.031 s (rows written in 0.065 s more)`,
//! identify's `time 0.140 s;`, the JSON keys `compute_time_s`, `sink_time_s`, `time_s`). Every
//! other number must match exactly: debug and release builds print the same numbers.
//!
//! **Skipped** commands are listed in [`RULES`] with their reason: `tandem serve` (a server
//! that runs until stopped), commands that are not `tandem` (`curl` needs a running server),
//! the ROS 2 bag example without `TANDEM_BAG_PYTHON` (the Python writer that makes its bag,
//! as in `tests/bag.rs`; required under CI), and slow commands (over about a minute in a debug
//! build), which run only with `TANDEM_TOUR_SLOW=1`. The test prints what it ran and skipped.
//!
//! **Bless mode.** After a deliberate change of output,
//! `TANDEM_TOUR_BLESS=1 cargo test -p tandem-cli --test readme_tour` rewrites the README's
//! output lines with what the commands print now. README lines that already match (after
//! normalisation, so their timings too) are kept as they are, `...` is kept, and nothing
//! outside the output lines changes. Review the diff: the prose around a block may quote
//! numbers that changed.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// Wall-clock contexts: a number is masked only when it sits between one of these prefixes
/// and its suffix (an empty suffix: at the end of the line).
const TIMINGS: &[(&str, &str)] = &[
    // simulate: "200000 steps in 0.031 s (rows written in 0.065 s more)"
    (" steps in ", " s (rows written in "),
    ("(rows written in ", " s more)"),
    // identify: "time 0.140 s; uncertainty: ..."
    ("time ", " s; uncertainty"),
    // JSON timing fields, should a tour block show JSON.
    ("\"compute_time_s\": ", ","),
    ("\"compute_time_s\": ", ""),
    ("\"sink_time_s\": ", ","),
    ("\"sink_time_s\": ", ""),
    ("\"time_s\": ", ","),
    ("\"time_s\": ", ""),
];

#[derive(Clone, Copy, Debug)]
enum Rule {
    /// Over about a minute in a debug build: run only with `TANDEM_TOUR_SLOW=1`. No command is
    /// that slow today: the slowest, `tune ... --method sigma --max-ms 1.3`, takes 15 s in a
    /// debug build (48 s on 2 cores shared with four builds).
    #[allow(dead_code)]
    Slow,
    /// Reads `run.mcap`, written first by the Python bag writer of `tests/bag.rs`.
    NeedsBag,
}

/// Commands that are not simply run, matched by the start of the command line (after `$ `).
/// Every rule must match a command of the README, so a stale rule fails the test.
const RULES: &[(&str, Rule)] = &[("tandem identify run.mcap", Rule::NeedsBag)];

/// Commands never run, whether or not the README shows one with `$ ` today (its `serve` and
/// `tandem-ros` commands are in `sh` blocks, without output). `tandem-ros ...` and `curl`
/// are not `tandem ` commands, so [`NOT_TANDEM`] skips them.
const NEVER: &[(&str, &str)] = &[(
    "tandem serve",
    "a server that runs until stopped (tested in tests/serve.rs)",
)];

const NOT_TANDEM: &str =
    "not a tandem command (tandem-ros needs robots; curl talks to a running `tandem serve`)";

/// One `$ ` command with the README output under it.
struct Cmd {
    /// 0-based index of the `$ ` line in the README.
    line: usize,
    text: String,
    /// README lines (0-based index, text) of its output.
    output: Vec<(usize, String)>,
}

struct Section {
    heading: String,
    cmds: Vec<Cmd>,
}

fn parse(readme: &str) -> Vec<Section> {
    let mut sections: Vec<Section> = vec![Section {
        heading: "(top)".into(),
        cmds: vec![],
    }];
    let mut fence: Option<String> = None;
    let mut in_cmd = false;
    for (i, line) in readme.lines().enumerate() {
        let trimmed = line.trim_start();
        if let Some(f) = &fence {
            if trimmed.starts_with(f.as_str()) && trimmed.trim_start_matches('`').trim().is_empty()
            {
                fence = None;
                in_cmd = false;
                continue;
            }
            let sec = sections.last_mut().unwrap();
            if let Some(cmd) = line.strip_prefix("$ ") {
                sec.cmds.push(Cmd {
                    line: i,
                    text: cmd.to_string(),
                    output: vec![],
                });
                in_cmd = true;
            } else if in_cmd {
                sec.cmds
                    .last_mut()
                    .unwrap()
                    .output
                    .push((i, line.to_string()));
            }
            continue;
        }
        if trimmed.starts_with("```") {
            let ticks = trimmed.len() - trimmed.trim_start_matches('`').len();
            fence = Some("`".repeat(ticks));
            continue;
        }
        // `## ` and `### ` start a section (one temporary directory); `#### ` stays in its
        // `###`, so a subsection can use the files of the section above it.
        if line.starts_with("## ") || line.starts_with("### ") {
            sections.push(Section {
                heading: line.to_string(),
                cmds: vec![],
            });
        }
    }
    assert!(fence.is_none(), "README.md: a fenced block is not closed");
    sections.retain(|s| !s.cmds.is_empty());
    sections
}

/// Masks the wall-clock numbers of one line (see [`TIMINGS`]).
fn mask_timings(line: &str) -> String {
    let mut out = line.to_string();
    for (prefix, suffix) in TIMINGS {
        let mut from = 0;
        while let Some(p) = out[from..].find(prefix) {
            let start = from + p + prefix.len();
            let len = number_len(&out[start..]);
            let rest = &out[start + len..];
            let ends = if suffix.is_empty() {
                rest.trim_end().is_empty()
            } else {
                rest.starts_with(suffix)
            };
            if len > 0 && ends {
                out.replace_range(start..start + len, "<time>");
                from = start + "<time>".len();
            } else {
                from = start;
            }
        }
    }
    out
}

/// Length of the decimal number (sign, digits, fraction, exponent) at the start of `s`.
fn number_len(s: &str) -> usize {
    let b = s.as_bytes();
    let mut i = 0;
    let digits = |i: &mut usize| {
        let s0 = *i;
        while *i < b.len() && b[*i].is_ascii_digit() {
            *i += 1;
        }
        *i > s0
    };
    if i < b.len() && (b[i] == b'-' || b[i] == b'+') {
        i += 1;
    }
    if !digits(&mut i) {
        return 0;
    }
    if i + 1 < b.len() && b[i] == b'.' && b[i + 1].is_ascii_digit() {
        i += 1;
        digits(&mut i);
    }
    if i < b.len() && (b[i] == b'e' || b[i] == b'E') {
        let mut j = i + 1;
        if j < b.len() && (b[j] == b'-' || b[j] == b'+') {
            j += 1;
        }
        if digits(&mut j) {
            i = j;
        }
    }
    i
}

fn normalise(line: &str) -> String {
    mask_timings(line.trim_end())
}

/// Longest common subsequence alignment of two line lists: pairs (a index, b index) of equal
/// lines, in order.
fn lcs(a: &[String], b: &[String]) -> Vec<(usize, usize)> {
    let (n, m) = (a.len(), b.len());
    let mut t = vec![vec![0u32; m + 1]; n + 1];
    for i in (0..n).rev() {
        for j in (0..m).rev() {
            t[i][j] = if a[i] == b[j] {
                t[i + 1][j + 1] + 1
            } else {
                t[i + 1][j].max(t[i][j + 1])
            };
        }
    }
    let (mut i, mut j, mut pairs) = (0, 0, vec![]);
    while i < n && j < m {
        if a[i] == b[j] {
            pairs.push((i, j));
            i += 1;
            j += 1;
        } else if t[i + 1][j] >= t[i][j + 1] {
            i += 1;
        } else {
            j += 1;
        }
    }
    pairs
}

/// A unified-style diff: ` ` both, `-` the README (with its line number), `+` the actual
/// output; unchanged lines more than 2 lines away from a change are left out.
fn diff(expected: &[(usize, String)], actual: &[String]) -> String {
    let e: Vec<String> = expected.iter().map(|(_, l)| normalise(l)).collect();
    let a: Vec<String> = actual.iter().map(|l| normalise(l)).collect();
    // (kind, text): ' ', '-' or '+'.
    let mut ops: Vec<(char, String)> = vec![];
    let (mut i, mut j) = (0, 0);
    let mut pairs = lcs(&e, &a);
    pairs.push((e.len(), a.len()));
    for (pi, pj) in pairs {
        while i < pi {
            ops.push((
                '-',
                format!("README.md:{}: {}", expected[i].0 + 1, expected[i].1),
            ));
            i += 1;
        }
        while j < pj {
            ops.push(('+', actual[j].clone()));
            j += 1;
        }
        if pi < e.len() {
            ops.push((
                ' ',
                format!("README.md:{}: {}", expected[pi].0 + 1, expected[pi].1),
            ));
        }
        i = pi + 1;
        j = pj + 1;
    }
    let near = |k: usize| {
        let lo = k.saturating_sub(2);
        let hi = (k + 3).min(ops.len());
        ops[lo..hi].iter().any(|(c, _)| *c != ' ')
    };
    let mut out = String::new();
    let mut gap = false;
    for (k, (c, text)) in ops.iter().enumerate() {
        if near(k) {
            if gap {
                out.push_str(" ...\n");
                gap = false;
            }
            let _ = writeln!(out, "{c}{text}");
        } else {
            gap = true;
        }
    }
    out
}

/// The README lines a command's output should be: the actual output, where a README line that
/// matches after normalisation is kept verbatim (its timings with it).
fn blessed(expected: &[(usize, String)], actual: &[String]) -> Vec<String> {
    let e: Vec<String> = expected.iter().map(|(_, l)| normalise(l)).collect();
    let a: Vec<String> = actual.iter().map(|l| normalise(l)).collect();
    let keep: BTreeMap<usize, usize> = lcs(&e, &a).into_iter().map(|(i, j)| (j, i)).collect();
    actual
        .iter()
        .enumerate()
        .map(|(j, l)| match keep.get(&j) {
            Some(&i) => expected[i].1.clone(),
            None => l.trim_end().to_string(),
        })
        .collect()
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), &target).unwrap();
        }
    }
}

fn flag(name: &str) -> bool {
    std::env::var_os(name).is_some_and(|v| !v.is_empty() && v != "0")
}

fn bag_python() -> Option<PathBuf> {
    match std::env::var_os("TANDEM_BAG_PYTHON") {
        Some(p) => Some(PathBuf::from(p)),
        None => {
            assert!(
                std::env::var_os("CI").is_none(),
                "CI must set TANDEM_BAG_PYTHON (see .ci/run)"
            );
            None
        }
    }
}

fn write_bag(py: &Path, dir: &Path) -> Result<(), String> {
    let script =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../tandem-bag/tests/python/write_bag.py");
    let o = Command::new(py)
        .arg(script)
        .arg("--out")
        .arg(dir.join("run.mcap"))
        .output()
        .map_err(|e| format!("cannot run {}: {e}", py.display()))?;
    if o.status.success() {
        Ok(())
    } else {
        Err(String::from_utf8_lossy(&o.stderr).into_owned())
    }
}

/// Runs one command line in `dir`; returns (success, output lines).
fn run(cmd: &str, dir: &Path) -> (bool, Vec<String>) {
    let bin = PathBuf::from(env!("CARGO_BIN_EXE_tandem"));
    let mut path = std::ffi::OsString::from(bin.parent().unwrap());
    if let Some(p) = std::env::var_os("PATH") {
        path.push(":");
        path.push(p);
    }
    // The newline before `}` keeps a trailing `# comment` from swallowing the brace.
    let script = format!("{{ {cmd}\n}} 2>&1");
    let o = Command::new("sh")
        .arg("-c")
        .arg(script)
        .current_dir(dir)
        .env("PATH", path)
        .env_remove("TANDEM_TOUR_BLESS")
        .output()
        .expect("run sh");
    let text = String::from_utf8_lossy(&o.stdout);
    let tmp = dir.to_string_lossy();
    let lines = text
        .lines()
        .map(|l| l.replace(&format!("{tmp}/"), "").replace(tmp.as_ref(), "."))
        .collect();
    (o.status.success(), lines)
}

#[test]
fn readme_tour_outputs_are_what_the_commands_print() {
    let readme_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../README.md");
    let readme = std::fs::read_to_string(&readme_path).expect("read README.md");
    let sections = parse(&readme);
    let bless = flag("TANDEM_TOUR_BLESS");
    let slow = flag("TANDEM_TOUR_SLOW");
    let scenarios = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");

    let mut used = vec![false; RULES.len()];
    let mut failures = String::new();
    let mut log = String::new();
    let (mut tested, mut skipped) = (0, 0);
    // (first README line, end line exclusive, new lines), for bless mode.
    let mut edits: Vec<(usize, usize, Vec<String>)> = vec![];

    for sec in &sections {
        let dir = tempfile::tempdir().unwrap();
        copy_dir(&scenarios, &dir.path().join("scenarios"));
        let _ = writeln!(log, "{} (one temporary directory)", sec.heading);
        for cmd in &sec.cmds {
            let at = format!("README.md:{}: $ {}", cmd.line + 1, cmd.text);
            let rule = RULES
                .iter()
                .position(|(p, _)| cmd.text.starts_with(p))
                .map(|k| {
                    used[k] = true;
                    RULES[k].1
                });
            let never = NEVER.iter().find(|(p, _)| cmd.text.starts_with(p));
            let skip = match (rule, never) {
                _ if !cmd.text.starts_with("tandem ") => Some(NOT_TANDEM.to_string()),
                (_, Some((_, why))) => Some(why.to_string()),
                (Some(Rule::Slow), _) if !slow => {
                    Some("slow in a debug build: run with TANDEM_TOUR_SLOW=1".into())
                }
                (Some(Rule::NeedsBag), _) => match bag_python() {
                    None => Some(
                        "needs TANDEM_BAG_PYTHON, the Python bag writer (see tests/bag.rs)".into(),
                    ),
                    Some(py) => {
                        write_bag(&py, dir.path()).unwrap_or_else(|e| panic!("{at}: {e}"));
                        None
                    }
                },
                _ => None,
            };
            if let Some(why) = skip {
                skipped += 1;
                let _ = writeln!(log, "skipped {at}: {why}");
                continue;
            }

            // The expected lines, without a final `...` (the rest is not shown).
            let mut expected = cmd.output.clone();
            let elided = expected.last().is_some_and(|(_, l)| l.trim_end() == "...");
            if elided {
                expected.pop();
            }
            assert!(
                expected.iter().all(|(_, l)| l.trim_end() != "..."),
                "{at}: `...` is supported only as the last output line"
            );
            let wants_error = expected.iter().any(|(_, l)| l.starts_with("error:"));

            let t0 = Instant::now();
            let (ok, mut actual) = run(&cmd.text, dir.path());
            let secs = t0.elapsed().as_secs_f64();
            tested += 1;
            let _ = writeln!(log, "ran {at} ({secs:.1} s)");
            if elided && actual.len() > expected.len() {
                actual.truncate(expected.len());
            }

            let same = expected.len() == actual.len()
                && expected
                    .iter()
                    .zip(&actual)
                    .all(|((_, e), a)| normalise(e) == normalise(a));
            let status_ok = ok != wants_error;
            if !status_ok {
                let _ = writeln!(
                    failures,
                    "\n{at}\n  exit status: {} (the README shows {})\n{}",
                    if ok { "success" } else { "failure" },
                    if wants_error { "an error" } else { "success" },
                    actual.join("\n")
                );
            }
            if !same {
                if bless && status_ok {
                    let mut new = blessed(&expected, &actual);
                    if elided {
                        new.push("...".into());
                    }
                    let end = cmd.output.last().map_or(cmd.line + 1, |(i, _)| i + 1);
                    edits.push((cmd.line + 1, end, new));
                } else {
                    let _ = writeln!(
                        failures,
                        "\n{at}\n--- README.md (lines starting `-`)\n+++ actual output (lines starting `+`)\n{}",
                        diff(&expected, &actual)
                    );
                }
            }
        }
    }
    eprintln!("{log}{tested} commands run, {skipped} skipped");

    for (k, (prefix, _)) in RULES.iter().enumerate() {
        if !used[k] {
            let _ = writeln!(
                failures,
                "\nthe rule for `{prefix}` matches no README command"
            );
        }
    }
    assert!(
        tested >= 10,
        "only {tested} README commands found: has the tour's layout changed?"
    );

    if bless && !edits.is_empty() {
        let mut lines: Vec<String> = readme.lines().map(str::to_string).collect();
        for (start, end, new) in edits.iter().rev() {
            eprintln!(
                "blessed README.md lines {}-{} ({} lines now)",
                start + 1,
                end,
                new.len()
            );
            lines.splice(start..end, new.iter().cloned());
        }
        let mut text = lines.join("\n");
        if readme.ends_with('\n') {
            text.push('\n');
        }
        std::fs::write(&readme_path, text).expect("write README.md");
    }
    assert!(
        failures.is_empty(),
        "the README tour has drifted from the commands (TANDEM_TOUR_BLESS=1 rewrites the README's outputs):\n{failures}"
    );
}

#[test]
fn only_numbers_said_to_be_wall_clock_times_are_masked() {
    assert_eq!(
        normalise("200000 steps in 0.031 s (rows written in 0.065 s more)  "),
        "200000 steps in <time> s (rows written in <time> s more)"
    );
    assert_eq!(
        normalise("time 0.140 s; uncertainty: h: profile likelihood"),
        "time <time> s; uncertainty: h: profile likelihood"
    );
    assert_eq!(
        normalise(r#"  "compute_time_s": 1.5e-2,"#),
        r#"  "compute_time_s": <time>,"#
    );
    // Not times: metrics, settling times, counts.
    for line in [
        "sigma    0.2384  4.214  0.0566       13.681           0.00    0.2670      0.5260",
        "fastest: smallest 2.0 % settling time with overshoot <= 0 %",
        "min body distance 0.5000 m at t = 138.06 s (collision below 0.260 m): no collision",
        "formation run (built-in default): 200 s at step 0.001 s, control period 0.001 s",
    ] {
        assert_eq!(normalise(line), line);
    }
}

#[test]
fn commands_and_their_outputs_are_parsed_per_section() {
    let md = "## A\n\n```text\n$ tandem a > x\nout 1\n\n$ tandem b x\nout 2\n```\n\n### B\n\n#### B1\n\n```sh\ntandem c\n```\n```text\n$ tandem d\n...\n```\n";
    let s = parse(md);
    assert_eq!(s.len(), 2);
    assert_eq!(s[0].heading, "## A");
    let c = &s[0].cmds;
    assert_eq!((c[0].line, c[0].text.as_str()), (3, "tandem a > x"));
    assert_eq!(c[0].output, vec![(4, "out 1".into()), (5, String::new())]);
    assert_eq!(c[1].output, vec![(7, "out 2".into())]);
    assert_eq!(s[1].heading, "### B");
    assert_eq!(s[1].cmds.len(), 1);
    assert_eq!(s[1].cmds[0].output, vec![(19, "...".into())]);
}
