//! Invariants of the kinematics and the formation geometry.
use proptest::prelude::*;
use tandem_robot::formation::{geometry, jacobian, jacobian_pinv_apply, points};
use tandem_robot::kinematics::{CachedPose, Pose};
use tandem_robot::DiffDrive;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// J = ∂p/∂q against central finite differences of eq. (6).
    #[test]
    fn jacobian_matches_finite_differences(
        x1 in -5.0f64..5.0, y1 in -5.0f64..5.0, dx in 0.05f64..3.0, ang in -3.1f64..3.1,
    ) {
        let q = [x1, y1, x1 + dx * ang.cos(), y1 + dx * ang.sin()];
        let j = jacobian(&q).unwrap();
        let h = 1e-6;
        for col in 0..4 {
            let (mut qp, mut qm) = (q, q);
            qp[col] += h;
            qm[col] -= h;
            let (a, b) = (geometry(&qp).to_vector(), geometry(&qm).to_vector());
            for row in 0..4 {
                let mut d = a[row] - b[row];
                if row == 3 {
                    d = tandem_robot::formation::wrap_angle(d);
                }
                let fd = d / (2.0 * h);
                prop_assert!((fd - j[(row, col)]).abs() < 1e-6 * (1.0 + j[(row, col)].abs()),
                    "J[{row},{col}] = {} vs fd {fd}", j[(row, col)]);
            }
        }
        // J⁺ applied to J v gives back v (J invertible for D > 0).
        let v = nalgebra::Vector4::new(0.3, -0.2, 0.7, 0.1);
        let jv = j * v;
        let back = jacobian_pinv_apply(&q, &[jv[0], jv[1], jv[2], jv[3]]);
        for i in 0..4 {
            prop_assert!((back[i] - v[i]).abs() < 1e-9);
        }
        // points() inverts geometry().
        let qq = points(&geometry(&q));
        for i in 0..4 {
            prop_assert!((qq[i] - q[i]).abs() < 1e-12);
        }
    }

    /// Inverse kinematics and the wheel map round-trip.
    #[test]
    fn kinematics_round_trips(
        r in 0.01f64..0.2, l in 0.05f64..0.5, a in prop_oneof![-0.5f64..-0.01, 0.01f64..0.5],
        phi in -10.0f64..10.0, v in -2.0f64..2.0, w in -5.0f64..5.0,
    ) {
        let d = DiffDrive::new(r, l, a).unwrap();
        let (xd, yd) = d.point_velocity(phi, v, w);
        let (v2, w2) = d.inverse(phi, xd, yd);
        prop_assert!((v2 - v).abs() < 1e-12 * (1.0 + v.abs()) && (w2 - w).abs() < 1e-11 * (1.0 + w.abs() / a.abs()));
        let (wr, wl) = d.wheel_speeds(v, w);
        let (v3, w3) = d.body_rates(wr, wl);
        prop_assert!((v3 - v).abs() < 1e-12 && (w3 - w).abs() < 1e-11);
        // Pose ↔ point.
        let pose = d.pose_from_point(1.0, -2.0, phi);
        let (px, py) = d.point_of(&pose);
        prop_assert!((px - 1.0).abs() < 1e-12 && (py + 2.0).abs() < 1e-12);
    }

    /// The incremental arc integrator matches the closed-form circle for any (v, ω), including
    /// ω → 0 and large turns per step (the non-Taylor branch), and its cached sin/cos follow φ.
    #[test]
    fn arc_integrator_matches_closed_form(
        v in -1.0f64..1.0, w in -40.0f64..40.0, phi0 in -3.0f64..3.0, dt in 1e-4f64..1e-2,
    ) {
        let mut p = CachedPose::new(Pose { x: 0.0, y: 0.0, phi: phi0 });
        let n = 3000;
        for _ in 0..n {
            p.advance(v, w, dt);
        }
        let t = n as f64 * dt;
        let phi = phi0 + w * t;
        let (ex, ey) = if w.abs() > 1e-12 {
            (v / w * (phi.sin() - phi0.sin()), -v / w * (phi.cos() - phi0.cos()))
        } else {
            (v * t * phi0.cos(), v * t * phi0.sin())
        };
        let tol = 1e-10 * (1.0 + v.abs() * t);
        prop_assert!((p.pose.x - ex).abs() < tol && (p.pose.y - ey).abs() < tol,
            "{} {} vs {ex} {ey}", p.pose.x, p.pose.y);
        // The cached sine and cosine follow the integrated heading to the rounding that the
        // sum φ += Δφ itself accumulates between resyncs (≤ 1024 ulp(φ) ≈ 1e-11 here).
        let (s, c) = p.pose.phi.sin_cos();
        prop_assert!((p.s - s).abs() < 2e-11 && (p.c - c).abs() < 2e-11, "{} {}", p.s - s, p.c - c);
        prop_assert!((p.pose.phi - phi).abs() < 1e-12 * (1.0 + phi.abs()) * n as f64);
    }
}
