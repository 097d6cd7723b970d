//! Locomotion from standing to standing: footholds, stance timing, pelvis path
//! and bounce of walking, running, sideways gaits, stairs, obstacles and hopping.

use glam::Vec2;
use rand::Rng;
use underfoot_drivers::Side;

use super::builder::PlanBuilder;
use super::oscillation::Oscillation;
use super::types::{Swing, side_index, swing_bump};
use crate::activity::{Direction, Gait, TerrainKind};
use crate::curve::Curve;

/// A gait's steps: how many, how often, along which axis and which foot leads.
struct Steps<'g> {
    gait: &'g Gait,
    /// Step period (one foot contact to the next), seconds.
    p: f64,
    steps: usize,
    /// Steps over which the gait ramps up from standing, and down again.
    n_ramp: usize,
    /// Direction of travel, take frame.
    travel: Vec2,
    lateral_sway: bool,
    /// The standing centre the gait starts from, take frame.
    standing: Vec2,
    lead: Side,
    /// Start of the gait and the first mid-stance, seconds.
    t_a: f64,
    t_mid0: f64,
}

impl Steps<'_> {
    /// Amplitude of step `k`, 0..1: up over the first steps, down over the last.
    fn ramp(&self, k: usize) -> f64 {
        let up = (k + 1) as f64 / (self.n_ramp + 1) as f64;
        let down = (self.steps - k) as f64 / (self.n_ramp + 1) as f64;
        up.min(down).min(1.0)
    }

    /// Duty factor of step `k`: a walk's (0.6 at least) while ramping.
    fn duty(&self, k: usize) -> f64 {
        let r = self.ramp(k);
        let start = self.gait.duty.max(0.6);
        start + (self.gait.duty - start) * r
    }

    /// A point of the travel axis through the standing centre, take frame.
    fn local(&self, c: f32) -> Vec2 {
        if self.travel.y.abs() > 0.5 {
            Vec2::new(self.standing.x, c * self.travel.y)
        } else {
            Vec2::new(c * self.travel.x, self.standing.y)
        }
    }

    fn side_of(&self, k: usize) -> Side {
        if k.is_multiple_of(2) {
            self.lead
        } else {
            self.lead.other()
        }
    }

    /// Fraction of a stance the foot spends rolling off (toe-off gaits only).
    fn frac_off(&self) -> f64 {
        if self.gait.pitch_off_rad.abs() > 0.02 {
            0.4
        } else {
            0.0
        }
    }
}

/// Fraction of a stance the foot spends rolling on after initial contact.
const FRAC_ON: f64 = 0.12;

/// Where the steps land: along-axis centres and ground heights, one per step
/// plus the closing one, and the obstacle (its along-axis centre) a step crosses.
struct Layout {
    centres: Vec<f32>,
    ground: Vec<f32>,
    obstacle_at: Vec<Option<f32>>,
}

impl PlanBuilder<'_> {
    /// Locomotion for about `seconds`, from standing to standing.
    pub fn locomotion(&mut self, gait: &Gait, seconds: f64, rng: &mut impl Rng) {
        if gait.hop {
            return self.hop(gait, seconds, rng);
        }
        let s = self.steps_of(gait, seconds, rng);
        let lay = self.lay_out(&s);
        // Standing stances end: the lead foot first, the other one step later.
        let (p, frac_off) = (s.p, s.frac_off());
        let ts_first = 2.0 * p * 0.62;
        self.lift(
            s.lead,
            s.t_a - frac_off * ts_first * 0.5,
            s.t_a,
            gait.pitch_off_rad * 0.6,
        );
        self.lift(
            s.lead.other(),
            s.t_a + p - frac_off * ts_first * 0.5,
            s.t_a + p,
            gait.pitch_off_rad * 0.8,
        );
        let c_init = self.centre.dot(s.travel);
        let mut prev_centre = [c_init, c_init];
        for k in 0..=s.steps {
            self.place_step(&s, &lay, k, &mut prev_centre);
        }
        self.end_gait(&s, &lay);
    }

    /// The steps of a gait from the standing centre (draws the sideways
    /// direction and the lead foot).
    fn steps_of<'g>(&self, gait: &'g Gait, seconds: f64, rng: &mut impl Rng) -> Steps<'g> {
        let t_a = self.t;
        let p = 1.0 / gait.cadence_hz;
        let (travel, lateral_sway) = match gait.direction {
            Direction::Forward => (Vec2::X, true),
            Direction::Backward => (-Vec2::X, true),
            Direction::Left => {
                if rng.random_bool(0.5) {
                    (Vec2::Y, false)
                } else {
                    (-Vec2::Y, false)
                }
            }
        };
        let n_ramp = ((1.0 / p).round() as usize).max(2);
        let steps = ((seconds / p).floor() as usize)
            .saturating_sub(2)
            .max(2 * n_ramp + 1);
        let mut lead = if rng.random_bool(0.5) {
            Side::Left
        } else {
            Side::Right
        };
        if let TerrainKind::Stairs { .. } = gait.terrain {
            lead = Side::Right;
        }
        let mut s = Steps {
            gait,
            p,
            steps,
            n_ramp,
            travel,
            lateral_sway,
            standing: self.centre,
            lead,
            t_a,
            t_mid0: 0.0,
        };
        let ts0 = s.duty(0) * 2.0 * p;
        s.t_mid0 = t_a + 2.0 * p - ts0 / 2.0;
        s
    }

    /// Lays the terrain out along the travel axis and places the steps on it.
    fn lay_out(&mut self, s: &Steps) -> Layout {
        let (gait, steps) = (s.gait, s.steps);
        let foot = self.subject.foot;
        let tread = foot.sole_length_m() + 0.07;
        let step_len = match gait.terrain {
            TerrainKind::Stairs { .. } => f64::from(tread),
            _ => gait.speed_mps * s.p,
        };
        let c_init = self.centre.dot(s.travel);
        let mut centres = Vec::with_capacity(steps + 1);
        let mut ground = Vec::with_capacity(steps + 1);
        let axis_world = {
            let w = self.world(s.travel) - self.world(Vec2::ZERO);
            w.normalize()
        };
        self.terrain.axis = axis_world;
        self.terrain.origin_m = self.world(Vec2::ZERO);
        match gait.terrain {
            TerrainKind::Stairs { rise_m, up } => {
                let a0 = c_init + foot.ball_forward_m + foot.toe_length_m + 0.03;
                let n = steps;
                for j in 1..=n {
                    let h = if up {
                        self.ground + j as f32 * rise_m
                    } else {
                        self.ground - j as f32 * rise_m
                    };
                    self.terrain.breaks.push((a0 + (j - 1) as f32 * tread, h));
                }
                for j in 1..=n {
                    centres.push(a0 + (j - 1) as f32 * tread + foot.heel_back_m + 0.02);
                    ground.push(self.terrain.height_along(*centres.last().expect("pushed")));
                }
            }
            _ => {
                let mut c = c_init;
                for k in 0..steps {
                    c += (step_len * s.ramp(k)) as f32;
                    centres.push(c);
                    ground.push(self.ground);
                }
            }
        }
        // The closing step brings the other foot beside the last one.
        centres.push(*centres.last().expect("at least one step"));
        ground.push(*ground.last().expect("at least one step"));
        let obstacle_at = self.lay_obstacles(s, &centres);
        Layout {
            centres,
            ground,
            obstacle_at,
        }
    }

    /// Boxes between steps every few steps of an obstacle course, off the
    /// ramps: which step crosses which (its along-axis centre).
    fn lay_obstacles(&mut self, s: &Steps, centres: &[f32]) -> Vec<Option<f32>> {
        let (steps, n_ramp) = (s.steps, s.n_ramp);
        let mut obstacle_at: Vec<Option<f32>> = vec![None; steps + 2];
        if let TerrainKind::Obstacles {
            height_m,
            depth_m,
            every_steps,
        } = s.gait.terrain
        {
            let mut k = n_ramp + 1;
            while k + n_ramp + 2 < steps {
                let mid = 0.5 * (centres[k] + centres[k + 1]);
                self.terrain
                    .breaks
                    .push((mid - depth_m / 2.0, self.ground + height_m));
                self.terrain.breaks.push((mid + depth_m / 2.0, self.ground));
                obstacle_at[k + 1] = Some(mid);
                obstacle_at[k + 2] = Some(mid);
                k += every_steps.max(3);
            }
        }
        obstacle_at
    }

    /// Step `k`: the foot lands at its foothold (and lifts again unless it is
    /// among the last two), and the pelvis passes over it at mid-stance.
    fn place_step(&mut self, s: &Steps, lay: &Layout, k: usize, prev_centre: &mut [f32; 2]) {
        let (gait, p, steps) = (s.gait, s.p, s.steps);
        let side = s.side_of(k);
        let ts = s.duty(k.min(steps - 1)) * 2.0 * p;
        let t_mid = s.t_mid0 + k as f64 * p;
        let t_on = t_mid - ts / 2.0;
        let t_off = t_mid + ts / 2.0;
        let c = lay.centres[k];
        let sign = if side == Side::Left { 1.0 } else { -1.0 };
        let centre_local = s.local(c);
        let (heel, yaw) = self.foothold(side, centre_local, lay.ground[k]);
        let from = prev_centre[side_index(side)];
        let swing = swing_into(gait, lay.obstacle_at[k], from, c);
        let closing = k == steps;
        let pitch_on = if closing {
            0.0
        } else {
            gait.pitch_on_rad * s.ramp(k).max(0.5) as f32
        };
        self.land(side, t_on, t_on + FRAC_ON * ts, pitch_on, heel, yaw, swing);
        if !closing && k + 2 <= steps {
            let pitch_off = gait.pitch_off_rad * s.ramp(k).max(0.5) as f32;
            self.lift(side, t_off - s.frac_off() * ts, t_off, pitch_off);
        }
        prev_centre[side_index(side)] = c;
        // The pelvis passes over each foothold at mid-stance, swaying toward it.
        let sway = if s.lateral_sway && !closing {
            sign * gait.sway_m * s.ramp(k)
        } else {
            0.0
        };
        self.keys.u.push((t_mid, f64::from(centre_local.x)));
        self.keys.v.push((t_mid, f64::from(centre_local.y) + sway));
        self.keys
            .z
            .push((t_mid, self.stand_z(lay.ground[k]) - 0.02));
        self.keys.ground.push((t_mid, f64::from(lay.ground[k])));
    }

    /// The gait's bounce and posture at full amplitude between the ramps, and
    /// standing again after the closing step.
    fn end_gait(&mut self, s: &Steps, lay: &Layout) {
        let (gait, p, steps, n_ramp) = (s.gait, s.p, s.steps, s.n_ramp);
        let t_last_mid = s.t_mid0 + steps as f64 * p;
        let t_end = t_last_mid + 0.6;
        let t_full = s.t_a + n_ramp as f64 * p;
        let t_fade = s.t_mid0 + (steps - n_ramp) as f64 * p;
        let ramp_curve = Curve::new(vec![
            (s.t_a, 0.0),
            (t_full, 1.0),
            (t_fade, 1.0),
            (t_last_mid, 0.0),
        ]);
        if gait.duty >= 0.5 {
            self.oscillations.push(Oscillation::Walk {
                amplitude_m: gait.bounce_m,
                period_s: p,
                t_mid: s.t_mid0,
                ramp: ramp_curve,
            });
        } else {
            self.oscillations.push(Oscillation::Bounce {
                period_s: p,
                stance_s: gait.duty * 2.0 * p,
                t_on: s.t_mid0 - gait.duty * p,
                ramp: ramp_curve,
            });
        }
        let k = &mut self.keys;
        k.lean
            .extend([(t_full, gait.lean_rad), (t_fade, gait.lean_rad)]);
        k.arm_gain.extend([
            (t_full, gait.arm_gain_rad_per_m),
            (t_fade, gait.arm_gain_rad_per_m),
        ]);
        k.elbow
            .extend([(t_full, gait.elbow_rad), (t_fade, gait.elbow_rad)]);
        let final_centre = s.local(lay.centres[steps]);
        self.centre = final_centre;
        self.ground = lay.ground[steps];
        self.t = t_end;
        self.stand_keys(t_end);
    }

    fn hop(&mut self, gait: &Gait, seconds: f64, rng: &mut impl Rng) {
        let t_a = self.t;
        let p = 1.0 / gait.cadence_hz;
        let ts = gait.duty * p;
        let hop = if rng.random_bool(0.5) {
            Side::Left
        } else {
            Side::Right
        };
        let free = hop.other();
        let sign = if hop == Side::Left { 1.0 } else { -1.0 };
        let n = ((seconds - 1.5) / p).floor().max(4.0) as usize;
        let n_ramp = 2;
        // Shift over the hopping foot, then lift the other one.
        let over = f64::from(sign * self.half_width()) * 0.8;
        let v_stand = f64::from(self.centre.y);
        self.keys.v.push((t_a + 0.5, v_stand + over));
        self.keys.bias.extend([
            (t_a, 0.5),
            (t_a + 0.5, if hop == Side::Left { 0.95 } else { 0.05 }),
        ]);
        self.lift(free, t_a + 0.5, t_a + 0.6, 0.0);
        let t_first = t_a + 1.2;
        self.lift(hop, t_first - 0.12, t_first, gait.pitch_off_rad * 0.7);
        let step = gait.speed_mps * p;
        let mut c = f64::from(self.centre.x);
        let ramp = |k: usize| -> f64 {
            let up = (k + 1) as f64 / (n_ramp + 1) as f64;
            let down = (n - k) as f64 / (n_ramp + 1) as f64;
            up.min(down).min(1.0)
        };
        let mut t_last_on = t_first;
        for k in 0..n {
            let t_on = t_first + (p - ts) + k as f64 * p;
            let t_off = t_on + ts;
            c += step * ramp(k);
            let centre = Vec2::new(c as f32, self.centre.y);
            let (heel, yaw) = self.foothold(hop, centre, self.ground);
            let swing = Swing::Step {
                lift_m: gait.clearance_m,
                peak: 0.5,
                rise: (0.0, 1.0),
            };
            self.land(
                hop,
                t_on,
                t_on + 0.25 * ts,
                gait.pitch_on_rad,
                heel,
                yaw,
                swing,
            );
            if k + 1 < n {
                self.lift(hop, t_off - 0.45 * ts, t_off, gait.pitch_off_rad);
            }
            self.keys.u.push((t_on + ts / 2.0, c));
            t_last_on = t_on;
        }
        let t_settle = t_last_on + 0.6;
        let centre = Vec2::new(c as f32, self.centre.y);
        let (heel, yaw) = self.foothold(free, centre, self.ground);
        self.land(
            free,
            t_settle,
            t_settle,
            0.0,
            heel,
            yaw,
            Swing::Carried {
                back_m: 0.25,
                up_m: 0.25,
            },
        );
        let t_end = t_settle + 0.6;
        self.keys.v.push((t_settle - 0.1, v_stand + over));
        self.keys
            .bias
            .extend([(t_settle - 0.05, if hop == Side::Left { 0.95 } else { 0.05 })]);
        // Every hop has its full flight, so the bounce is at full amplitude from
        // the first push-off to the last landing.
        let ramp_curve = Curve::new(vec![
            (t_first - 0.45, 0.0),
            (t_first - 0.5 * ts, 1.0),
            (t_last_on + 0.5 * ts, 1.0),
            (t_last_on + ts + 0.3, 0.0),
        ]);
        self.oscillations.push(Oscillation::Bounce {
            period_s: p,
            stance_s: ts,
            t_on: t_first + (p - ts),
            ramp: ramp_curve,
        });
        let z_hop = self.stand_z(self.ground) - 0.03;
        let k = &mut self.keys;
        k.z.extend([(t_first, z_hop), (t_last_on, z_hop)]);
        k.lean
            .extend([(t_first, gait.lean_rad), (t_last_on, gait.lean_rad)]);
        k.elbow
            .extend([(t_first, gait.elbow_rad), (t_last_on, gait.elbow_rad)]);
        self.centre = centre;
        self.t = t_end;
        self.stand_keys(t_end);
    }
}

/// How a foot swings from the along-axis centre `from` to `c`. Over an
/// obstacle the swing peaks toward it (not all the way: a late peak would slam
/// the foot down) and is lifted so that the sole clears the box by 8 cm where
/// it crosses.
fn swing_into(gait: &Gait, obstacle: Option<f32>, from: f32, c: f32) -> Swing {
    let (lift_m, peak) = match (gait.terrain, obstacle) {
        (TerrainKind::Obstacles { height_m, .. }, Some(mid)) if (c - from).abs() > 1e-3 => {
            let at = (mid - from) / (c - from);
            let peak = at.clamp(0.35, 0.65);
            ((height_m + 0.08) / swing_bump(at, peak), peak)
        }
        _ => (gait.clearance_m, 0.5),
    };
    let rise = match gait.terrain {
        TerrainKind::Stairs { up: true, .. } => (0.0, 0.45),
        TerrainKind::Stairs { up: false, .. } => (0.55, 1.0),
        _ => (0.0, 1.0),
    };
    Swing::Step { lift_m, peak, rise }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::plan::Plan;
    use crate::session::session_subjects;

    fn gait(terrain: TerrainKind) -> Gait {
        Gait {
            speed_mps: 1.2,
            cadence_hz: 2.0,
            duty: 0.6,
            direction: Direction::Forward,
            pitch_on_rad: 0.3,
            pitch_off_rad: -0.6,
            clearance_m: 0.05,
            sway_m: 0.02,
            bounce_m: 0.015,
            lean_rad: 0.05,
            arm_gain_rad_per_m: 0.5,
            elbow_rad: 0.4,
            terrain,
            hop: false,
        }
    }

    /// A plan of `seconds` of the gait from standing at the origin facing +X,
    /// the gait's start and end.
    fn plan_of(gait: &Gait, seconds: f64) -> (Plan, f64, f64) {
        let subject = &session_subjects(1, 8)[0];
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut b = PlanBuilder::new(subject, 0.0, Vec2::ZERO, 0.0, 0.0);
        b.stand(1.0, &mut rng);
        let t_a = b.time();
        b.locomotion(gait, seconds, &mut rng);
        let t_end = b.time();
        (b.finish(), t_a, t_end)
    }

    #[test]
    fn a_walk_ramps_up_to_full_steps_and_closes_beside_the_last_foot() {
        let g = gait(TerrainKind::Flat);
        let (plan, t_a, t_end) = plan_of(&g, 10.0);
        // Period p = 0.5 s; ramp over round(1 / p) = 2 steps; 10 / p - 2 = 18
        // steps plus the closing one, alternating feet: 10 and 9 new stances
        // after each foot's standing one.
        let mut counts = [plan.feet[0].len(), plan.feet[1].len()];
        counts.sort();
        assert_eq!(counts, [10, 11]);
        // First mid-stance at t_a + 2p - duty 2p / 2 = t_a + 0.7 s; the last
        // (step 18) 9 s later, standing 0.6 s after it.
        assert!((t_end - (t_a + 0.7 + 9.0 + 0.6)).abs() < 1e-9);
        // Steps of speed x p = 0.6 m at full amplitude (ramp 1/3, 2/3, 1 ...
        // 1, 2/3, 1/3): 16 full steps in all, 9.6 m; step 8's centre is at
        // 0.6 (1/3 + 2/3 + 7) = 4.8 m.
        assert!((plan.pelvis_u.at(t_end + 1.0) - 9.6).abs() < 1e-5);
        let t_mid8 = t_a + 0.7 + 8.0 * 0.5;
        assert!((plan.pelvis_u.at(t_mid8) - 4.8).abs() < 1e-5);
        // Full-amplitude stances last duty x 2p = 0.6 s; the same foot's
        // heels 1.2 m apart.
        let lead = if plan.feet[0].len() == 11 { 0 } else { 1 };
        let st = &plan.feet[lead];
        for k in 3..6 {
            assert!((st[k].t_off - st[k].t_on - 0.6).abs() < 1e-9, "stance {k}");
            assert!((st[k + 1].heel_m.x - st[k].heel_m.x - 1.2).abs() < 1e-5);
        }
        // Both feet on the ground side by side at the end.
        let (l, r) = (plan.feet[0].last().unwrap(), plan.feet[1].last().unwrap());
        assert_eq!((l.t_off, r.t_off), (FOREVER, FOREVER));
        assert!((l.heel_m.x - r.heel_m.x).abs() < 1e-5);
        match &plan.oscillations[0] {
            Oscillation::Walk {
                amplitude_m,
                period_s,
                t_mid,
                ..
            } => {
                assert_eq!((*amplitude_m, *period_s), (0.015, 0.5));
                assert!((t_mid - (t_a + 0.7)).abs() < 1e-12);
            }
            o => panic!("{o:?}"),
        }
    }

    const FOREVER: f64 = crate::plan::FOREVER_S;

    #[test]
    fn stairs_up_rise_one_step_per_foothold_from_the_right_foot() {
        let g = gait(TerrainKind::Stairs {
            rise_m: 0.17,
            up: true,
        });
        let (plan, _, t_end) = plan_of(&g, 6.0);
        // 6 / 0.5 - 2 = 10 steps: 10 stairs, one tread (sole + 7 cm) apart.
        let breaks = &plan.terrain.breaks;
        assert_eq!(breaks.len(), 10);
        let subject = &session_subjects(1, 8)[0];
        let tread = subject.foot.sole_length_m() + 0.07;
        for (j, w) in breaks.windows(2).enumerate() {
            assert!((w[1].0 - w[0].0 - tread).abs() < 1e-5);
            assert!((w[1].1 - 0.17 * (j + 2) as f32).abs() < 1e-5);
        }
        // The right foot leads: its first new stance is on the first stair.
        assert!((plan.feet[1][1].heel_m.z - 0.17).abs() < 1e-6);
        assert!((plan.ground_z.at(t_end + 1.0) - 1.7).abs() < 1e-5);
    }

    #[test]
    fn hopping_lands_on_one_foot_with_the_other_carried() {
        let g = Gait {
            cadence_hz: 2.5,
            duty: 0.4,
            hop: true,
            ..gait(TerrainKind::Flat)
        };
        let (plan, t_a, _) = plan_of(&g, 6.0);
        // p = 0.4 s: floor((6 - 1.5) / p) = 11 hops after the standing stance;
        // the free foot lifts once and comes down once.
        let (hop, free) = if plan.feet[0].len() > plan.feet[1].len() {
            (&plan.feet[0], &plan.feet[1])
        } else {
            (&plan.feet[1], &plan.feet[0])
        };
        assert_eq!((hop.len(), free.len()), (12, 2));
        assert!((free[0].t_off - (t_a + 0.6)).abs() < 1e-12);
        // Stances of duty x p = 0.16 s, one period apart.
        for k in 1..10 {
            assert!((hop[k].t_off - hop[k].t_on - 0.16).abs() < 1e-9);
            assert!((hop[k + 1].t_on - hop[k].t_on - 0.4).abs() < 1e-9);
        }
        match &plan.oscillations[0] {
            Oscillation::Bounce {
                period_s, stance_s, ..
            } => assert_eq!((*period_s, *stance_s), (0.4, 0.4 * 0.4)),
            o => panic!("{o:?}"),
        }
    }

    #[test]
    fn an_obstacle_swing_clears_the_box_by_8_cm_where_it_crosses() {
        let g = gait(TerrainKind::Obstacles {
            height_m: 0.2,
            depth_m: 0.15,
            every_steps: 4,
        });
        // From 0 to 1 with the box at 0.3: the peak clamps to 0.35, and the
        // lift puts the bump at 0.3 at 0.28 m.
        let Swing::Step { lift_m, peak, .. } = swing_into(&g, Some(0.3), 0.0, 1.0) else {
            panic!()
        };
        assert_eq!(peak, 0.35);
        assert!((lift_m * swing_bump(0.3, 0.35) - 0.28).abs() < 1e-6);
        // No box: the gait's clearance at mid-swing.
        assert_eq!(
            swing_into(&g, None, 0.0, 1.0),
            Swing::Step {
                lift_m: 0.05,
                peak: 0.5,
                rise: (0.0, 1.0)
            }
        );
    }
}
