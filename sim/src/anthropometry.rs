//! Simulated people: subject metadata drawn in realistic ranges, a skeleton scaled
//! from the height with per-bone variability, the foot's contact geometry and the
//! segment masses that place the centre of mass.

use glam::Vec3;
use rand::Rng;
use rand_distr::{Distribution, Normal};
use underfoot_drivers::insole::outline_m;
use underfoot_drivers::{SEGMENT_COUNT, Segment, Sex, Skeleton, Subject};

/// Height of the reference skeleton below, metres.
pub const REFERENCE_HEIGHT_M: f32 = 1.75;

/// Rest offsets of a 1.75 m adult (metres, Z up, X forward, Y left), each in its
/// parent's frame, arms out to the sides as in MVN's identity pose. Rough
/// anthropometric proportions (Winter's segment lengths), not a measured subject.
pub fn reference_skeleton() -> Skeleton {
    use Segment::*;
    let mut o = [Vec3::ZERO; SEGMENT_COUNT];
    let mut set = |s: Segment, x: f32, y: f32, z: f32| o[s.index()] = Vec3::new(x, y, z);
    set(Pelvis, 0.0, 0.0, 0.95);
    set(L5, 0.0, 0.0, 0.10);
    set(L3, 0.0, 0.0, 0.10);
    set(T12, 0.0, 0.0, 0.09);
    set(T8, 0.0, 0.0, 0.09);
    set(Neck, 0.0, 0.0, 0.13);
    set(Head, 0.0, 0.0, 0.09);
    for (sign, side) in [(-1.0, RIGHT), (1.0, LEFT)] {
        let [shoulder, upper, fore, hand, hip, knee, ankle, toe] = side;
        set(shoulder, 0.0, sign * 0.03, 0.07);
        set(upper, 0.0, sign * 0.15, 0.0);
        set(fore, 0.0, sign * 0.28, 0.0);
        set(hand, 0.0, sign * 0.25, 0.0);
        set(hip, 0.0, sign * 0.08, 0.0);
        set(knee, 0.0, 0.0, -0.44);
        set(ankle, 0.0, 0.0, -0.43);
        set(toe, 0.16, 0.0, -0.08);
    }
    Skeleton { offsets_m: o }
}

const RIGHT: [Segment; 8] = [
    Segment::RightShoulder,
    Segment::RightUpperArm,
    Segment::RightForeArm,
    Segment::RightHand,
    Segment::RightUpperLeg,
    Segment::RightLowerLeg,
    Segment::RightFoot,
    Segment::RightToe,
];
const LEFT: [Segment; 8] = [
    Segment::LeftShoulder,
    Segment::LeftUpperArm,
    Segment::LeftForeArm,
    Segment::LeftHand,
    Segment::LeftUpperLeg,
    Segment::LeftLowerLeg,
    Segment::LeftFoot,
    Segment::LeftToe,
];

/// The foot as the ground sees it, in the foot segment's frame (origin at the
/// ankle joint, X forward, Z up), metres. The toe segment's origin is the ball of
/// the foot and lies on the sole, so a flat foot has heel, ball and toe tip at
/// sole height `-ankle_height_m`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FootGeometry {
    pub ankle_height_m: f32,
    /// Heel contact point behind the ankle.
    pub heel_back_m: f32,
    /// Ball of the foot (toe origin) ahead of the ankle.
    pub ball_forward_m: f32,
    /// Toe tip ahead of the ball.
    pub toe_length_m: f32,
    /// The insole under this foot: length and width, metres.
    pub insole_length_m: f32,
    pub insole_width_m: f32,
}

impl FootGeometry {
    pub fn sole_length_m(&self) -> f32 {
        self.heel_back_m + self.ball_forward_m + self.toe_length_m
    }

    /// A point of Moticon's normalised insole frame (X heel -0.5 to toe +0.5,
    /// Y medial positive) in the foot segment's frame. `left` flips Y: the medial
    /// side of the left foot is the body's right.
    pub fn insole_point(&self, x: f32, y: f32, left: bool) -> Vec3 {
        let lateral = if left { -y } else { y };
        Vec3::new(
            -self.heel_back_m + (x + 0.5) * self.insole_length_m,
            lateral * self.insole_width_m,
            -self.ankle_height_m,
        )
    }
}

/// Mass fractions of the body carried by each segment (de Leva 1996, trunk split
/// over the MVN spine segments; toes take a fifth of the foot).
const MASS_FRACTION: [f32; SEGMENT_COUNT] = [
    0.1117, // Pelvis
    0.0817, // L5
    0.0816, // L3
    0.0798, // T12
    0.0798, // T8
    0.0150, // Neck
    0.0544, // Head
    0.0000, // RightShoulder
    0.0271, // RightUpperArm
    0.0162, // RightForeArm
    0.0061, // RightHand
    0.0000, // LeftShoulder
    0.0271, // LeftUpperArm
    0.0162, // LeftForeArm
    0.0061, // LeftHand
    0.1416, // RightUpperLeg
    0.0433, // RightLowerLeg
    0.0110, // RightFoot
    0.0027, // RightToe
    0.1416, // LeftUpperLeg
    0.0433, // LeftLowerLeg
    0.0110, // LeftFoot
    0.0027, // LeftToe
];

/// A simulated subject: the metadata that goes to `subjects.csv`, the skeleton that
/// goes to the MVNX file, and what the simulator needs to move it.
#[derive(Clone, Debug)]
pub struct SimSubject {
    pub subject: Subject,
    pub skeleton: Skeleton,
    pub foot: FootGeometry,
    /// Each segment's centre of mass in its own frame, metres.
    pub com_offsets_m: [Vec3; SEGMENT_COUNT],
    pub mass_fraction: [f32; SEGMENT_COUNT],
}

impl SimSubject {
    /// A subject of the given anthropometry with the reference proportions scaled
    /// to its height and `bone_scale` applied per bone group (1.0 everywhere gives
    /// the reference body scaled uniformly).
    pub fn new(subject: Subject, bone_scale: &BoneScale) -> SimSubject {
        let height_scale = subject.height_cm / 100.0 / REFERENCE_HEIGHT_M;
        let mut skeleton = reference_skeleton();
        let (insole_length_m, insole_width_m) =
            outline_m(subject.insole_size).unwrap_or((0.2742, 0.0975));
        let sole = insole_length_m;
        let foot = FootGeometry {
            ankle_height_m: 0.08 * height_scale * bone_scale.ankle,
            heel_back_m: 0.22 * sole,
            ball_forward_m: 0.55 * sole,
            toe_length_m: 0.23 * sole,
            insole_length_m,
            insole_width_m,
        };
        for s in Segment::ALL {
            let i = s.index();
            let k = height_scale * bone_scale.factor(s);
            skeleton.offsets_m[i] *= k;
        }
        // The feet follow the shoe, not the height: the ground model relies on it.
        for toe in [Segment::LeftToe, Segment::RightToe] {
            skeleton.offsets_m[toe.index()] =
                Vec3::new(foot.ball_forward_m, 0.0, -foot.ankle_height_m);
        }
        // Hip height follows from the legs so that standing feet rest on the ground.
        let leg = skeleton.bone_length_m(Segment::LeftLowerLeg)
            + skeleton.bone_length_m(Segment::LeftFoot);
        skeleton.offsets_m[0] = Vec3::new(0.0, 0.0, leg + foot.ankle_height_m);
        let com_offsets_m = std::array::from_fn(|i| {
            let s = Segment::ALL[i];
            let children: Vec<Vec3> = Segment::ALL
                .iter()
                .filter(|c| {
                    c.parent() == Some(s)
                        && !matches!(c, Segment::LeftUpperLeg | Segment::RightUpperLeg)
                })
                .map(|c| skeleton.offsets_m[c.index()])
                .collect();
            match s {
                Segment::Head => Vec3::new(0.0, 0.0, 0.11 * height_scale),
                Segment::LeftHand | Segment::RightHand => {
                    0.4 * skeleton.offsets_m[i].normalize() * 0.19 * height_scale
                }
                Segment::LeftToe | Segment::RightToe => {
                    Vec3::new(0.5 * foot.toe_length_m, 0.0, 0.01)
                }
                Segment::LeftFoot | Segment::RightFoot => {
                    Vec3::new(0.3 * foot.ball_forward_m, 0.0, -0.5 * foot.ankle_height_m)
                }
                _ if children.is_empty() => Vec3::ZERO,
                _ => 0.5 * children.iter().copied().sum::<Vec3>() / children.len() as f32,
            }
        });
        SimSubject {
            subject,
            skeleton,
            foot,
            com_offsets_m,
            mass_fraction: MASS_FRACTION,
        }
    }

    /// Hip-to-ankle length of the shorter leg, metres: what reach limits use.
    pub fn leg_m(&self) -> f32 {
        let sk = &self.skeleton;
        (sk.bone_length_m(Segment::LeftLowerLeg) + sk.bone_length_m(Segment::LeftFoot))
            .min(sk.bone_length_m(Segment::RightLowerLeg) + sk.bone_length_m(Segment::RightFoot))
    }

    pub fn mass_kg(&self) -> f32 {
        self.subject.weight_kg
    }

    /// Centre of mass from global segment poses, metres.
    pub fn centre_of_mass(
        &self,
        orientations: &[glam::Quat; SEGMENT_COUNT],
        positions: &[Vec3; SEGMENT_COUNT],
    ) -> Vec3 {
        let mut sum = Vec3::ZERO;
        for i in 0..SEGMENT_COUNT {
            sum += self.mass_fraction[i] * (positions[i] + orientations[i] * self.com_offsets_m[i]);
        }
        sum
    }
}

/// Per-bone-group length factors: people's proportions differ by a few percent.
#[derive(Clone, Debug, PartialEq)]
pub struct BoneScale {
    pub spine: f32,
    pub neck: f32,
    /// Clavicle: shoulder joint to the upper arm's origin.
    pub shoulder: f32,
    pub upper_arm: f32,
    pub forearm: f32,
    pub hip_width: f32,
    pub thigh: f32,
    pub shank: f32,
    pub ankle: f32,
    /// Small left/right difference of the limbs (fraction, left longer if positive).
    pub asymmetry: f32,
}

impl BoneScale {
    pub const UNIT: BoneScale = BoneScale {
        spine: 1.0,
        neck: 1.0,
        shoulder: 1.0,
        upper_arm: 1.0,
        forearm: 1.0,
        hip_width: 1.0,
        thigh: 1.0,
        shank: 1.0,
        ankle: 1.0,
        asymmetry: 0.0,
    };

    /// Draws factors with the given standard deviation (0.03 is a few percent).
    pub fn random(rng: &mut impl Rng, std: f32) -> BoneScale {
        let n = Normal::new(1.0f32, std).expect("finite std");
        let mut f = || n.sample(rng).clamp(1.0 - 3.0 * std, 1.0 + 3.0 * std);
        BoneScale {
            spine: f(),
            neck: f(),
            shoulder: f(),
            upper_arm: f(),
            forearm: f(),
            hip_width: f(),
            thigh: f(),
            shank: f(),
            ankle: f(),
            asymmetry: (f() - 1.0) * 0.1,
        }
    }

    fn factor(&self, s: Segment) -> f32 {
        use Segment::*;
        let side = match s.side() {
            Some(underfoot_drivers::Side::Left) => 1.0 + 0.5 * self.asymmetry,
            Some(underfoot_drivers::Side::Right) => 1.0 - 0.5 * self.asymmetry,
            None => 1.0,
        };
        // A segment's offset is the bone that ends at its origin: the forearm's
        // offset is the upper arm's length, and so on down each limb.
        side * match s {
            Pelvis => 1.0,
            L5 | L3 | T12 | T8 | LeftShoulder | RightShoulder => self.spine,
            Neck | Head => self.neck,
            LeftUpperArm | RightUpperArm => self.shoulder,
            LeftForeArm | RightForeArm => self.upper_arm,
            LeftHand | RightHand => self.forearm,
            LeftUpperLeg | RightUpperLeg => self.hip_width,
            LeftLowerLeg | RightLowerLeg => self.thigh,
            LeftFoot | RightFoot => self.shank,
            LeftToe | RightToe => 1.0,
        }
    }
}

/// Draws a subject: sex (about a quarter female, as in UnderPressure's and most
/// labs' cohorts), age 20–55, height by sex, weight from a body-mass index of
/// 24.5 ± 2.8 plus the equipment, shoe length from the height, and the OpenGo
/// insole size whose outline fits that shoe.
pub fn random_subject(rng: &mut impl Rng, id: &str) -> SimSubject {
    let female = rng.random_bool(0.25);
    let (mean, std): (f32, f32) = if female { (166.0, 6.0) } else { (178.0, 6.5) };
    let height_cm = Normal::new(mean, std)
        .expect("finite")
        .sample(rng)
        .clamp(mean - 2.5 * std, mean + 2.5 * std);
    let bmi: f32 = Normal::new(24.5f32, 2.8)
        .expect("finite")
        .sample(rng)
        .clamp(19.0, 31.0);
    let h_m = height_cm / 100.0;
    let equipment_kg = 2.5;
    let weight_kg = (bmi * h_m * h_m + equipment_kg).round();
    let shoe_length_cm =
        (0.166 * height_cm + Normal::new(0.0f32, 0.6).expect("finite").sample(rng)).round();
    let arm_span_cm = (height_cm * Normal::new(1.0f32, 0.02).expect("finite").sample(rng)).round();
    let insole_size = insole_size_for_shoe(shoe_length_cm);
    let subject = Subject {
        id: id.to_string(),
        sex: Some(if female { Sex::Female } else { Sex::Male }),
        age_years: Some(rng.random_range(20..=55)),
        height_cm: height_cm.round(),
        shoe_length_cm,
        arm_span_cm: Some(arm_span_cm),
        weight_kg,
        insole_size,
    };
    let bones = BoneScale::random(rng, 0.03);
    SimSubject::new(subject, &bones)
}

/// The largest OpenGo size (3..=7) whose insole is at least 2 cm shorter than the
/// shoe (UnderPressure: 27–28 cm shoes wore size 4, 30 cm size 6).
pub fn insole_size_for_shoe(shoe_length_cm: f32) -> u8 {
    let room = shoe_length_cm / 100.0 - 0.02;
    (3u8..=7)
        .rev()
        .find(|s| outline_m(*s).is_some_and(|(length, _)| length <= room))
        .unwrap_or(3)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn mass_fractions_sum_to_one() {
        let s: f32 = MASS_FRACTION.iter().sum();
        assert!((s - 1.0).abs() < 1e-3, "{s}");
    }

    #[test]
    fn standing_feet_rest_on_the_ground() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for i in 0..20 {
            let s = random_subject(&mut rng, &format!("S{i}"));
            let q = [glam::Quat::IDENTITY; SEGMENT_COUNT];
            let p = s.skeleton.forward_kinematics(s.skeleton.offsets_m[0], &q);
            // The left leg sets the hip height; the right one differs by the
            // subject's leg-length asymmetry (below 1 %).
            assert!(
                p[Segment::LeftToe.index()].z.abs() < 1e-5,
                "{}",
                p[Segment::LeftToe.index()].z
            );
            assert!(p[Segment::RightToe.index()].z.abs() < 0.01);
            s.subject.validate().unwrap();
            assert!((3..=7).contains(&s.subject.insole_size));
        }
    }

    #[test]
    fn shoe_sizes_map_to_underpressure_insoles() {
        // UnderPressure: 27-28 cm shoes wore size 4, 30 cm size 6.
        assert_eq!(insole_size_for_shoe(27.0), 4);
        assert_eq!(insole_size_for_shoe(28.0), 4);
        assert_eq!(insole_size_for_shoe(30.0), 6);
        assert_eq!(insole_size_for_shoe(22.0), 3);
    }
}
