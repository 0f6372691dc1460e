//! The reference's clock: the time at which the controller reads its reference, which lags
//! the loop's clock by the pauses the vehicle has been through.
//!
//! A reference is a function of time. A vehicle that was stopped for a while (its controller
//! withheld its commands and its plant's failsafe braked) is, when it resumes, some way behind
//! a reference that has flown on; catching up means flying at the input limits into a
//! reference that may by then have stopped, and overshooting it. [`ReferenceClock::resume`]
//! instead moves the reference's clock back to the point of the reference, since the pause
//! began, nearest to where the vehicle is: the mission resumes where the vehicle stopped.
//! Without a pause the lag is zero and the reference is read at the loop's time.

use hexa_scenario::Reference;

/// Resolution of the search for the nearest reference point \[s\].
const SEARCH_STEP_S: f64 = 0.01;

/// How far before the pause the nearest point is looked for \[s\]: a vehicle stops behind
/// the pose its reference had at the pause, by its tracking lag — small in free flight, but
/// a vehicle giving way to others or to a sphere can be seconds behind. Short against a
/// periodic reference's period, so the search does not find the same point a lap earlier.
const LOOK_BEFORE_PAUSE_S: f64 = 3.0;

/// The lag of the reference's clock behind the loop's.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ReferenceClock {
    lag_s: f64,
}

impl ReferenceClock {
    /// The reference's time at loop time `t`.
    pub fn at(&self, t: f64) -> f64 {
        t - self.lag_s
    }

    /// The current lag \[s\] (never negative, never decreasing).
    pub fn lag_s(&self) -> f64 {
        self.lag_s
    }

    /// Resumes after a pause that began at loop time `paused_from_s`, with the vehicle at
    /// `position` at loop time `t`: the reference's clock is set back to the reference time,
    /// between shortly before the pause and now, whose pose is nearest `position` (the latest
    /// such time on a tie, so a reference that has stopped adds no lag). Returns the lag added.
    pub fn resume(
        &mut self,
        reference: &Reference,
        paused_from_s: f64,
        t: f64,
        position: [f64; 3],
    ) -> f64 {
        let now = self.at(t);
        let from = (self.at(paused_from_s) - LOOK_BEFORE_PAUSE_S).max(0.0);
        if !(now.is_finite() && from.is_finite() && position.iter().all(|p| p.is_finite())) {
            return 0.0;
        }
        let distance2 = |tau: f64| {
            let pose = reference.pose_at(tau);
            (0..3).map(|i| (pose[i] - position[i]).powi(2)).sum::<f64>()
        };
        let (mut best_tau, mut best) = (now, distance2(now));
        let steps = ((now - from) / SEARCH_STEP_S).floor().max(0.0) as usize;
        for k in 1..=steps {
            let tau = now - k as f64 * SEARCH_STEP_S;
            let d = distance2(tau);
            if d < best - 1e-12 {
                (best_tau, best) = (tau, d);
            }
        }
        let added = now - best_tau;
        self.lag_s += added;
        added
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hexa_scenario::Waypoint;

    /// 1 m/s along x from t = 0 to t = 10, then held at x = 10.
    fn straight_line() -> Reference {
        Reference::Waypoints {
            points: vec![
                Waypoint {
                    t_s: 0.0,
                    pose: [0.0, 0.0, 1.0, 0.0],
                },
                Waypoint {
                    t_s: 10.0,
                    pose: [10.0, 0.0, 1.0, 0.0],
                },
            ],
        }
    }

    #[test]
    fn a_vehicle_stopped_at_x_resumes_from_the_reference_at_x() {
        let reference = straight_line();
        let mut clock = ReferenceClock::default();
        assert_eq!(clock.at(3.0), 3.0);
        // Paused at t = 3 s, stopped at x = 3.4 m; heard again at t = 6 s.
        let added = clock.resume(&reference, 3.0, 6.0, [3.4, 0.1, 1.0]);
        assert!((added - 2.6).abs() < 0.011, "{added}");
        assert!((clock.at(6.0) - 3.4).abs() < 0.011);
        // A second pause adds to the first.
        // Paused again at t = 7 s (reference time 4.4 s), stopped at x = 4 m; heard at 9 s.
        let added = clock.resume(&reference, 7.0, 9.0, [4.0, 0.0, 1.0]);
        assert!((added - 2.4).abs() < 0.011, "{added}");
        assert!((clock.lag_s() - 5.0).abs() < 0.02);
    }

    #[test]
    fn a_vehicle_well_behind_its_reference_resumes_from_where_it_is() {
        let reference = straight_line();
        let mut clock = ReferenceClock::default();
        // Paused at t = 6 s while 2 s behind (it gave way), stopped at x = 4.1 m; heard at 8 s.
        let added = clock.resume(&reference, 6.0, 8.0, [4.1, 0.3, 1.0]);
        assert!((clock.at(8.0) - 4.1).abs() < 0.011, "{added}");
    }

    #[test]
    fn a_reference_that_has_stopped_adds_no_lag_and_bad_input_adds_none() {
        let reference = straight_line();
        let mut clock = ReferenceClock::default();
        // Stopped at the end (beside it): every time since the end ties; the latest is now.
        assert_eq!(clock.resume(&reference, 12.0, 15.0, [10.0, 0.2, 1.0]), 0.0);
        assert_eq!(
            clock.resume(&reference, 3.0, 6.0, [f64::NAN, 0.0, 1.0]),
            0.0
        );
        assert_eq!(clock.lag_s(), 0.0);
        // Stopped 1 m short of the end: the last metre is flown again, not jumped.
        clock.resume(&reference, 12.0, 15.0, [9.0, 0.0, 1.0]);
        assert!((clock.at(15.0) - 9.0).abs() < 0.011);
    }
}
