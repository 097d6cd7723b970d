//! What a user chooses of a cleanup: where the contacts come from, and
//! overrides of the published settings ([`CleanupConfig`]'s defaults), as
//! `underfoot cleanup` takes them (clap's `Args` with the `clap` feature).

use super::CleanupConfig;

/// Where the contacts come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum ContactsFrom {
    /// Γ of Ψ's vGRFs (the checkpoint's).
    Psi,
    /// The input's own `contact_*` labels (a dataset take).
    Dataset,
}

impl ContactsFrom {
    /// The name the command line and the provenance use.
    pub fn name(self) -> &'static str {
        match self {
            ContactsFrom::Psi => "psi",
            ContactsFrom::Dataset => "dataset",
        }
    }
}

/// Settings that replace the published ones where given.
#[derive(Clone, Debug, Default, PartialEq)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct CleanupOverrides {
    /// Adam iterations N (published: 100).
    #[cfg_attr(feature = "clap", arg(long))]
    pub iterations: Option<usize>,
    /// Adam's learning rate (published: 1e-2).
    #[cfg_attr(feature = "clap", arg(long))]
    pub learning_rate: Option<f64>,
    /// ω_q, quaternion norms (published: 1e-3).
    #[cfg_attr(feature = "clap", arg(long))]
    pub quaternion_weight: Option<f64>,
    /// ω_t, pelvis velocity deviation (published: 1e2).
    #[cfg_attr(feature = "clap", arg(long))]
    pub trajectory_weight: Option<f64>,
    /// ω_c, contact points to their targets (published: 1e-5).
    #[cfg_attr(feature = "clap", arg(long))]
    pub contact_weight: Option<f64>,
    /// ω_v, MSLE of Ψ's vGRFs to the input's (published: 5e-5).
    #[cfg_attr(feature = "clap", arg(long))]
    pub vgrf_weight: Option<f64>,
    /// The IK-only variant: ω_v = 0.
    #[cfg_attr(feature = "clap", arg(long))]
    pub no_vgrf_loss: bool,
    /// Frames of each contact range's smoothed edges (published: 5).
    #[cfg_attr(feature = "clap", arg(long))]
    pub margin: Option<usize>,
    /// Skip the published final smoothing pass.
    #[cfg_attr(feature = "clap", arg(long))]
    pub no_smoothing: bool,
}

impl CleanupOverrides {
    /// The published settings with these in their place; `no_vgrf_loss`
    /// wins over `vgrf_weight`.
    pub fn config(&self) -> CleanupConfig {
        let d = CleanupConfig::default();
        CleanupConfig {
            iterations: self.iterations.unwrap_or(d.iterations),
            learning_rate: self.learning_rate.unwrap_or(d.learning_rate),
            quaternion_weight: self.quaternion_weight.unwrap_or(d.quaternion_weight),
            trajectory_weight: self.trajectory_weight.unwrap_or(d.trajectory_weight),
            contact_weight: self.contact_weight.unwrap_or(d.contact_weight),
            vgrf_weight: if self.no_vgrf_loss {
                0.0
            } else {
                self.vgrf_weight.unwrap_or(d.vgrf_weight)
            },
            margin: self.margin.unwrap_or(d.margin),
            smoothing: if self.no_smoothing { None } else { d.smoothing },
            contact: d.contact,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cleanup::smooth::Smoothing;

    #[test]
    fn no_override_is_the_published_configuration() {
        let c = CleanupOverrides::default().config();
        assert_eq!(c, CleanupConfig::default());
        assert_eq!(c.iterations, 100);
        assert_eq!(c.vgrf_weight, 5e-5);
        assert_eq!(c.smoothing, Some(Smoothing::default()));
    }

    #[test]
    fn overrides_replace_their_settings_and_the_flags_switch_terms_off() {
        let o = CleanupOverrides {
            iterations: Some(7),
            learning_rate: Some(0.5),
            quaternion_weight: Some(2.0),
            trajectory_weight: Some(3.0),
            contact_weight: Some(4.0),
            vgrf_weight: Some(6.0),
            margin: Some(2),
            ..CleanupOverrides::default()
        };
        let c = o.config();
        assert_eq!((c.iterations, c.learning_rate, c.margin), (7, 0.5, 2));
        assert_eq!(
            [
                c.quaternion_weight,
                c.trajectory_weight,
                c.contact_weight,
                c.vgrf_weight
            ],
            [2.0, 3.0, 4.0, 6.0]
        );
        assert!(c.smoothing.is_some());
        let off = CleanupOverrides {
            no_vgrf_loss: true,
            no_smoothing: true,
            ..o
        }
        .config();
        assert_eq!(off.vgrf_weight, 0.0);
        assert_eq!(off.smoothing, None);
        assert_eq!(off.contact_weight, 4.0);
    }

    #[test]
    fn contact_sources_are_named_as_on_the_command_line() {
        assert_eq!(ContactsFrom::Psi.name(), "psi");
        assert_eq!(ContactsFrom::Dataset.name(), "dataset");
    }
}
