//! Several controllers' main phases from one closed grasp, in lock step.
//!
//! Until two controllers answer a tick differently, their trials are the same trajectory:
//! the world, the sensors and the estimates evolve from the same state under the same
//! joint targets, and only the controllers' own records (their answers, statuses and
//! control times) differ. So the trajectory is simulated once for all of them; at the
//! first tick where some controllers' new joint targets differ bit for bit from the
//! others', the trial is copied and each group of agreeing controllers goes on with its
//! own copy. Each controller's outcome is the one its own run from the closed grasp gives,
//! bit for bit (`tests/montecarlo.rs` holds every shipped study's controllers to it).
//! In the shipped studies every controller holds until the first perturbation, and the
//! ones that never need to refine hold to the end of a mild trial.
//!
//! The wall-clock figures of an outcome (`wall_time`, `physics_time`, `sense_time`) are
//! those of the trajectory it shares: the time spent simulating it once, reported by every
//! controller that rode it. Only `control_time` is each controller's own.

use super::trial::{ControllerRecords, Trial};
use super::{ClosedGrasp, TrialConfig, TrialOutcome};
use crate::model::HandModel;
use crate::refine::{ControlOutput, Controller};
use crate::sim::SimError;
use std::panic::{AssertUnwindSafe, catch_unwind};

/// Why one controller's run failed.
#[derive(Clone, Debug, PartialEq)]
pub enum MemberFailure {
    /// The simulation refused a setting or a command.
    Sim(SimError),
    /// A panic, with its message (one per run: a panic in the shared trajectory is every
    /// sharing controller's, as it would have been in each one's own run).
    Panicked(String),
}

/// A controller riding another's trial: its own records, kept until it parts.
struct Follower<'a> {
    index: usize,
    ctrl: &'a mut dyn Controller,
    own: ControllerRecords,
}

/// A trial (run by its leader's controller) and the controllers that agree with it so far.
struct Group<'a> {
    trial: Trial<'a>,
    leader: usize,
    followers: Vec<Follower<'a>>,
}

type Results = Vec<Option<Result<TrialOutcome, MemberFailure>>>;

/// A follower's answer at a tick: the follower, what it said and the call's time, s.
type Answer<'a> = (Follower<'a>, ControlOutput, f64);

/// Runs the main phase of every controller from `closed`, sharing the trajectory while
/// they agree (see the module). One result per controller, in their order.
pub fn run_shared<'a>(
    hand: &'a HandModel,
    cfg: &'a TrialConfig,
    controllers: Vec<&'a mut dyn Controller>,
    closed: &ClosedGrasp,
) -> Vec<Result<TrialOutcome, MemberFailure>> {
    let mut results: Results = controllers.iter().map(|_| None).collect();
    let joints = hand.num_joints();
    // Controllers at different control rates tick at different steps: one group per rate.
    let mut pending: Vec<Group<'a>> = Vec::new();
    for (index, ctrl) in controllers.into_iter().enumerate() {
        let rate = ctrl.rate_divisor().max(1) as u64;
        if let Some(g) = pending.iter_mut().find(|g| g.trial.rate() == rate) {
            g.followers.push(Follower {
                index,
                ctrl,
                own: ControllerRecords::new(joints),
            });
            continue;
        }
        match catch(|| Trial::from_closed(hand, cfg, ctrl, closed.clone())) {
            Ok(Ok(trial)) => pending.push(Group {
                trial,
                leader: index,
                followers: Vec::new(),
            }),
            Ok(Err(e)) => results[index] = Some(Err(MemberFailure::Sim(e))),
            Err(m) => results[index] = Some(Err(MemberFailure::Panicked(m))),
        }
    }
    while let Some(g) = pending.pop() {
        run_group(g, &mut pending, &mut results);
    }
    results
        .into_iter()
        .map(|r| r.expect("every controller's run ends"))
        .collect()
}

/// Runs `g` to its end, or to the tick where all its controllers disagree with the
/// leader and it has no controller left; the groups that part from it go to `pending`.
fn run_group<'a>(mut g: Group<'a>, pending: &mut Vec<Group<'a>>, results: &mut Results) {
    let (mut lead_key, mut key) = (Vec::new(), Vec::new());
    loop {
        let tick = match catch(|| {
            let tick = g.trial.advance()?;
            if tick.is_some() {
                g.trial.prepare_control();
            }
            Ok(tick)
        }) {
            Ok(Ok(t)) => t,
            Ok(Err(e)) => return fail(g, &MemberFailure::Sim(e), results),
            Err(m) => return fail(g, &MemberFailure::Panicked(m), results),
        };
        if let Some((time, slip)) = tick {
            let lead = catch(|| g.trial.consult_own(time));
            if lead.is_ok() {
                g.trial.targets_after(None, &mut lead_key);
            }
            // Every follower's answer: the ones that agree stay, the others part in groups
            // of equal answers, each led by its first member.
            // (Nothing is allocated on a tick where every follower stays.)
            let mut parting: Vec<(Vec<f64>, Vec<Answer<'a>>)> = Vec::new();
            let mut i = 0;
            while i < g.followers.len() {
                let answer = {
                    let (trial, f) = (&g.trial, &mut g.followers[i]);
                    catch(|| trial.consult(&mut *f.ctrl, time, &mut f.own.dq))
                };
                let (out, us) = match answer {
                    Ok(a) => a,
                    Err(m) => {
                        let f = g.followers.remove(i);
                        results[f.index] = Some(Err(MemberFailure::Panicked(m)));
                        continue;
                    }
                };
                g.trial
                    .targets_after(Some(&g.followers[i].own.dq), &mut key);
                if lead.is_ok() && same_bits(&key, &lead_key) {
                    g.followers[i].own.count(out, us);
                    i += 1;
                    continue;
                }
                let f = g.followers.remove(i);
                if let Some((_, members)) = parting.iter_mut().find(|(k, _)| same_bits(k, &key)) {
                    members.push((f, out, us));
                } else {
                    parting.push((key.clone(), vec![(f, out, us)]));
                }
            }
            for (_, members) in parting {
                let mut members = members.into_iter();
                let (first, out, us) = members.next().expect("a parting group has a member");
                let mut trial = g.trial.fork(first.ctrl);
                trial.adopt(&first.own);
                let mut followers = Vec::new();
                for (mut f, out, us) in members {
                    f.own.count(out, us);
                    followers.push(f);
                }
                let mut part = Group {
                    trial,
                    leader: first.index,
                    followers,
                };
                match catch(|| part.trial.finish_own_tick(time, slip, out, us)) {
                    Ok(Ok(())) => pending.push(part),
                    Ok(Err(e)) => fail(part, &MemberFailure::Sim(e), results),
                    Err(m) => fail(part, &MemberFailure::Panicked(m), results),
                }
            }
            let (out, us) = match lead {
                Ok(a) => a,
                Err(m) => {
                    // Every follower agreeing with a leader that has no answer: none.
                    debug_assert!(g.followers.is_empty());
                    results[g.leader] = Some(Err(MemberFailure::Panicked(m)));
                    return;
                }
            };
            match catch(|| g.trial.finish_own_tick(time, slip, out, us)) {
                Ok(Ok(())) => {}
                Ok(Err(e)) => return fail(g, &MemberFailure::Sim(e), results),
                Err(m) => return fail(g, &MemberFailure::Panicked(m), results),
            }
        }
        if g.trial.is_over() {
            return finish(g, results);
        }
    }
}

/// Every controller of `g` scored on its own copy of the trial.
fn finish(g: Group<'_>, results: &mut Results) {
    let Group {
        trial,
        leader,
        followers,
    } = g;
    for f in followers {
        let mut own = trial.fork(f.ctrl);
        own.adopt(&f.own);
        results[f.index] = Some(catch(|| own.finish()).map_err(MemberFailure::Panicked));
    }
    results[leader] = Some(catch(|| trial.finish()).map_err(MemberFailure::Panicked));
}

/// `failure` for every controller of `g`.
fn fail(g: Group<'_>, failure: &MemberFailure, results: &mut Results) {
    results[g.leader] = Some(Err(failure.clone()));
    for f in g.followers {
        results[f.index] = Some(Err(failure.clone()));
    }
}

/// Whether two target vectors are the same bit for bit.
fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// Runs `f`, a panic turned into its message.
fn catch<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    catch_unwind(AssertUnwindSafe(f)).map_err(|p| panic_message(p.as_ref()))
}

/// A panic's message (its `&str` or `String` payload; empty otherwise).
pub(crate) fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_default()
}
