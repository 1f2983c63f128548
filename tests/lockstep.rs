//! Controllers sharing one trajectory while they agree (`runner::run_shared`): each one's
//! outcome must be the one its own run from the same closed grasp gives, bit for bit,
//! whether it stays with the others to the end, parts from them, ticks at another rate or
//! panics half-way.

use std::path::Path;
use std::sync::atomic::AtomicBool;
use tactile_grasp::refine::{
    ControlInput, ControlOutput, ControlStatus, Controller, ControllerKind,
};
use tactile_grasp::runner::{MemberFailure, Trial, TrialOutcome, run_shared};

/// A controller that delegates to `inner`, optionally at another control rate, panics at
/// its `panic_at`-th tick, and with `relabel` reports the same answers with a status and a
/// cost of its own (so that only its records tell it from `inner`).
struct Wrapped {
    inner: Box<dyn Controller>,
    rate: Option<usize>,
    panic_at: Option<usize>,
    relabel: bool,
    ticks: usize,
}

impl Controller for Wrapped {
    fn name(&self) -> &'static str {
        "wrapped"
    }
    fn rate_divisor(&self) -> usize {
        self.rate.unwrap_or_else(|| self.inner.rate_divisor())
    }
    fn control(&mut self, input: &ControlInput, delta: &mut [f64]) -> ControlOutput {
        self.ticks += 1;
        if Some(self.ticks) == self.panic_at {
            panic!("boom at tick {}", self.ticks);
        }
        let out = self.inner.control(input, delta);
        if self.relabel {
            return ControlOutput {
                status: ControlStatus::Step,
                cost: self.ticks as f64,
            };
        }
        out
    }
    fn reset(&mut self) {
        self.inner.reset()
    }
}

#[test]
fn shared_trajectories_give_each_controller_its_own_run_bit_for_bit() {
    let path = Path::new("scenarios/montecarlo/payload_slip.toml");
    let sc = tactile_grasp::scenario::load(path).unwrap();
    let hand = &sc.hand;
    let setup = sc.spec.setup(hand).unwrap();
    let cfg = sc.spec.trial(hand).unwrap();
    let ccfg = sc.spec.controller_config().unwrap();
    let pitches = tactile_grasp::tactile::pad_pitches(hand);
    let closed = Trial::close(hand, &setup, &cfg, &AtomicBool::new(false)).unwrap();
    let builtin = |k: ControllerKind| k.build(hand, &pitches, &ccfg);
    let wrapped = |k: ControllerKind, rate: Option<usize>, panic_at: Option<usize>| {
        Box::new(Wrapped {
            inner: builtin(k),
            rate,
            panic_at,
            relabel: false,
            ticks: 0,
        }) as Box<dyn Controller>
    };
    let relabelled = |k: ControllerKind| {
        Box::new(Wrapped {
            inner: builtin(k),
            rate: None,
            panic_at: None,
            relabel: true,
            ticks: 0,
        }) as Box<dyn Controller>
    };
    // open-loop, its copy and a relabelled copy agree to the end; grip and qp part from
    // them at the payload (t = 0.2 s); a copy at twice the control rate runs on its own; a
    // copy of open-loop that follows it panics at its 30th tick; at a third rate, the
    // leader of a group panics at its 10th tick and its follower goes on alone.
    let make = || -> Vec<Box<dyn Controller>> {
        vec![
            builtin(ControllerKind::OpenLoop),
            builtin(ControllerKind::Grip),
            wrapped(ControllerKind::OpenLoop, None, None),
            builtin(ControllerKind::Qp),
            wrapped(ControllerKind::OpenLoop, Some(5), None),
            wrapped(ControllerKind::OpenLoop, None, Some(30)),
            wrapped(ControllerKind::OpenLoop, Some(7), Some(10)),
            wrapped(ControllerKind::OpenLoop, Some(7), None),
            relabelled(ControllerKind::OpenLoop),
        ]
    };
    let mut shared_ctls = make();
    let shared = run_shared(
        hand,
        &cfg,
        shared_ctls
            .iter_mut()
            .map(|c| &mut **c as &mut dyn Controller)
            .collect(),
        &closed,
    );
    let text = |o: &TrialOutcome| {
        let checks = sc.spec.expect.check(o, &sc.spec.perturbation_times());
        (
            tactile_grasp::report::summary(path, &sc.spec, o, &checks).to_string(),
            tactile_grasp::report::timeseries_csv(o),
        )
    };
    let mut own_ctls = make();
    for (i, (got, ctl)) in shared.iter().zip(own_ctls.iter_mut()).enumerate() {
        let panics = match i {
            5 => Some("boom at tick 30"),
            6 => Some("boom at tick 10"),
            _ => None,
        };
        if let Some(m) = panics {
            assert!(
                matches!(got, Err(MemberFailure::Panicked(g)) if g == m),
                "controller {i}: {:?}",
                got.as_ref().err()
            );
            continue;
        }
        let mut t = Trial::from_closed(hand, &cfg, ctl.as_mut(), closed.clone()).unwrap();
        while t.step().unwrap() {}
        let alone = t.finish();
        let got = got.as_ref().unwrap();
        let (a, b) = (text(got), text(&alone));
        assert!(a.0 == b.0, "controller {i}: summary differs");
        assert!(a.1 == b.1, "controller {i}: timeseries differs");
        assert_eq!(got.ticks.len(), alone.ticks.len());
    }
    // The cases above are the ones meant: the copy shared open-loop's trajectory to the
    // end, grip's is another, and the copy at rate 5 ticked twice as often.
    let ok = |i: usize| shared[i].as_ref().unwrap();
    let poses = |o: &TrialOutcome| -> Vec<[f64; 7]> {
        o.ticks
            .iter()
            .map(|t| {
                let p = t.object_pose;
                let (v, r) = (p.translation.vector, p.rotation);
                [v.x, v.y, v.z, r.w, r.i, r.j, r.k]
            })
            .collect()
    };
    assert_eq!(poses(ok(0)), poses(ok(2)));
    assert_eq!(poses(ok(0)), poses(ok(8)));
    assert_eq!(
        ok(8).statuses.get(&ControlStatus::Step),
        Some(&(ok(8).ticks.len() as u64))
    );
    assert_ne!(poses(ok(0)), poses(ok(1)));
    assert_eq!(ok(4).ticks.len(), 2 * ok(0).ticks.len());
}
