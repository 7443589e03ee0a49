//! The issue-4 benchmark: 200 s of the paper's formation at a 1 ms step, two robots, PI-sigma
//! wheel loops (the built-in default scenario's values), through `tandem_robot::simulate`;
//! and the same cascade as one plain, hand-inlined loop (no structure: arrays of state,
//! coefficients computed once), the "how fast can it be" reference the issue names. Both
//! record a row every 10 ms and keep the same error and distance statistics.
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use tandem_robot::{simulate, FormationConfig, WheelSetup};

#[path = "../tests/common/mod.rs"]
mod common;
use common::paper_config;

/// One wheel's state in the plain loop: ZOH coefficients of the exact-delay FOPDT and a ring.
struct PlainWheel {
    cy: f64,
    ca: f64,
    cb: f64,
    buf: Vec<f64>,
    w: usize,
    y: f64,
    kp: f64,
    ki_ts: f64,
    i: f64,
    u: f64,
    r: f64,
    max: f64,
}

fn plain_loop(cfg: &FormationConfig) -> (f64, f64, usize) {
    let dt = cfg.step;
    let mk = |s: &WheelSetup| {
        let p = s.actual;
        let ratio = p.h() / dt;
        let m = ratio.floor();
        let f = ratio - m;
        let (x1, x2) = (f * dt / p.t(), (1.0 - f) * dt / p.t());
        PlainWheel {
            cy: (-x1 - x2).exp(),
            ca: p.k() * (-x2).exp() * -(-x1).exp_m1(),
            cb: p.k() * -(-x2).exp_m1(),
            buf: vec![0.0; m as usize + 2],
            w: 0,
            y: 0.0,
            kp: s.gains.kp(),
            ki_ts: s.gains.ki() * dt,
            i: 0.0,
            u: 0.0,
            r: 0.0,
            max: s.design.k().abs() * 12.0,
        }
    };
    let mut wh: Vec<PlainWheel> = cfg
        .robots
        .iter()
        .flat_map(|r| r.actuators().map(mk))
        .collect();
    let (a, l, rr) = (0.1, 0.1, 0.035);
    // x, y, phi, sin phi, cos phi
    let mut pose = [[0.0f64; 5]; 2];
    for (k, r) in cfg.robots.iter().enumerate() {
        let (point, heading) = r.start();
        let (s, c) = heading.sin_cos();
        pose[k] = [point[0] - a * c, point[1] - a * s, heading, s, c];
    }
    let kg = cfg.law.gains();
    let n = (cfg.duration / dt).round() as usize;
    let mut rows: Vec<[f64; 8]> = Vec::with_capacity(n / 10 + 1);
    let (mut sum2, mut min_d2) = (0.0, f64::INFINITY);
    for step in 0..=n {
        let t = step as f64 * dt;
        let (s0, c0) = (pose[0][3], pose[0][4]);
        let (s1, c1) = (pose[1][3], pose[1][4]);
        let sc = [(s0, c0), (s1, c1)];
        let q = [
            pose[0][0] + a * c0,
            pose[0][1] + a * s0,
            pose[1][0] + a * c1,
            pose[1][1] + a * s1,
        ];
        let (dx, dy) = (q[2] - q[0], q[3] - q[1]);
        let d = (dx * dx + dy * dy).sqrt();
        let p = [0.5 * (q[0] + q[2]), 0.5 * (q[1] + q[3]), d, dy.atan2(dx)];
        let (sw, cw) = (0.1 * t).sin_cos();
        let pd = [0.1 * t, 0.5 * sw, 0.5, std::f64::consts::FRAC_PI_2];
        let pdd = [0.1, 0.05 * cw, 0.0, 0.0];
        let mut e = [0.0; 4];
        for i in 0..4 {
            e[i] = pd[i] - p[i];
        }
        if e[3] > std::f64::consts::PI {
            e[3] -= std::f64::consts::TAU;
        } else if e[3] <= -std::f64::consts::PI {
            e[3] += std::f64::consts::TAU;
        }
        sum2 += e[0] * e[0] + e[1] * e[1];
        let (bx, by) = (pose[0][0] - pose[1][0], pose[0][1] - pose[1][1]);
        min_d2 = f64::min(min_d2, bx * bx + by * by);
        if step % 10 == 0 {
            rows.push([t, p[0], p[1], p[2], p[3], q[0], q[1], wh[0].y]);
        }
        if step == n {
            break;
        }
        let v: [f64; 4] = std::array::from_fn(|i| pdd[i] + kg[i] * e[i]);
        let (cu, su) = (dx / d, dy / d);
        let (hd, hb) = (0.5 * v[2], 0.5 * d * v[3]);
        let (ox, oy) = (cu * hd - su * hb, su * hd + cu * hb);
        let qd = [v[0] - ox, v[1] - oy, v[0] + ox, v[1] + oy];
        for k in 0..2 {
            let (s, c) = sc[k];
            let (xd, yd) = (qd[2 * k], qd[2 * k + 1]);
            let vb = c * xd + s * yd;
            let wb = (c * yd - s * xd) / a;
            let mut wr = (vb + l * wb) / rr;
            let mut wl = (vb - l * wb) / rr;
            let f = (wr.abs() / wh[2 * k].max).max(wl.abs() / wh[2 * k + 1].max);
            if f > 1.0 {
                wr /= f;
                wl /= f;
            }
            wh[2 * k].r = wr;
            wh[2 * k + 1].r = wl;
            let er = wr - wh[2 * k].y;
            let el = wl - wh[2 * k + 1].y;
            let ur = wh[2 * k].kp * er + wh[2 * k].i;
            let ul = wh[2 * k + 1].kp * el + wh[2 * k + 1].i;
            let mx = ur.abs().max(ul.abs());
            let sat = if mx > 12.0 { 12.0 / mx } else { 1.0 };
            for (j, (ee, uu)) in [(2 * k, (er, ur)), (2 * k + 1, (el, ul))] {
                let applied = uu * sat;
                let st = wh[j].ki_ts * ee;
                let pushes = (uu > applied && st > 0.0) || (uu < applied && st < 0.0);
                if !pushes {
                    wh[j].i += st;
                }
                wh[j].u = applied;
            }
        }
        for k in 0..2 {
            let (r0, l0) = (wh[2 * k].y, wh[2 * k + 1].y);
            for w in &mut wh[2 * k..2 * k + 2] {
                let len = w.buf.len();
                w.buf[w.w] = w.u;
                let ia = if w.w + 1 == len { 0 } else { w.w + 1 };
                let ib = if ia + 1 == len { 0 } else { ia + 1 };
                w.y = w.cy * w.y + w.ca * w.buf[ia] + w.cb * w.buf[ib];
                w.w = ia;
            }
            let wr = 0.5 * (r0 + wh[2 * k].y);
            let wl = 0.5 * (l0 + wh[2 * k + 1].y);
            let vb = 0.5 * rr * (wr + wl);
            let wb = 0.5 * rr * (wr - wl) / l;
            let x = wb * dt;
            let (s, c) = sc[k];
            let x2 = x * x;
            let (sinc, cosc) = if x.abs() <= 0.03 {
                (
                    1.0 - x2 / 6.0 * (1.0 - x2 / 20.0 * (1.0 - x2 / 42.0)),
                    -x / 2.0 * (1.0 - x2 / 12.0 * (1.0 - x2 / 30.0 * (1.0 - x2 / 56.0))),
                )
            } else {
                let (sd, cd) = x.sin_cos();
                (sd / x, (cd - 1.0) / x)
            };
            let vdt = vb * dt;
            pose[k][0] += vdt * (s * cosc + c * sinc);
            pose[k][1] += vdt * (s * sinc - c * cosc);
            pose[k][2] += x;
            if step % 1024 == 1023 {
                (pose[k][3], pose[k][4]) = pose[k][2].sin_cos();
            } else {
                let (sd, cm1) = (sinc * x, cosc * x);
                pose[k][3] = s + (s * cm1 + c * sd);
                pose[k][4] = c + (c * cm1 - s * sd);
            }
        }
    }
    (sum2, min_d2.sqrt(), rows.len())
}

fn bench(c: &mut Criterion) {
    let cfg = paper_config();
    // The two must agree (same cascade); a cheap guard that the reference is the same work.
    let valid = cfg.clone().validate().expect("valid");
    let out = common::run(cfg.clone()).expect("runs");
    let (_, min_d, _) = plain_loop(&cfg);
    assert!(
        (out.summary.min_distance_m - min_d).abs() < 1e-6,
        "{} vs {min_d}",
        out.summary.min_distance_m
    );
    let mut g = c.benchmark_group("cascade");
    g.sample_size(20);
    g.bench_function("tandem_simulate_200s_1ms_pi", |b| {
        b.iter(|| {
            let mut rows = Vec::with_capacity(valid.rows());
            simulate(black_box(&valid), &mut rows, |_| {}).expect("runs");
            rows
        })
    });
    g.bench_function("plain_loop_200s_1ms_pi", |b| {
        b.iter(|| plain_loop(black_box(&cfg)))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
