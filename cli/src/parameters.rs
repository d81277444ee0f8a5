//! The protocol flags of `tawdi reproduce`: one flag per entry of the core's
//! parameter registry ([`tawdi::parameter::PARAMETERS`]), generated, so that
//! a parameter added there is a flag here with its help, its domain and its
//! check, and conflicts with `--sweep` like the rest of the protocol flags.

use clap::{Arg, ArgMatches, Command};
use tawdi::parameter::{Kind, PARAMETERS, Parameter, Value, Values};

/// The registry's values given on the command line.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ProtocolFlags {
    /// The values given, in registry order.
    pub values: Values,
}

/// The id of the argument that every protocol flag conflicts with.
pub const SWEEP: &str = "sweep";

/// `cmd` with one flag per parameter of `registry`: `--{flag}` (its
/// short name and other names as hidden aliases), its help with the
/// domain, parsed and checked by the parameter, in conflict with the
/// [`SWEEP`] argument if `cmd` has one.
pub fn augment(mut cmd: Command, registry: &[&'static Parameter]) -> Command {
    let has_sweep = cmd.get_arguments().any(|a| a.get_id() == SWEEP);
    for &p in registry {
        let mut arg = Arg::new(p.key)
            .long(p.flag)
            .value_name(if p.kind == Kind::Count { "N" } else { "X" })
            .help(p.help_text())
            .value_parser(move |s: &str| p.parse(s));
        if p.key != p.flag {
            arg = arg.alias(p.key);
        }
        if has_sweep {
            arg = arg.conflicts_with(SWEEP);
        }
        cmd = cmd.arg(arg);
    }
    cmd
}

/// The values of `registry`'s flags in `m`.
pub fn read(m: &ArgMatches, registry: &[&'static Parameter]) -> Values {
    let mut values = Values::new();
    for &p in registry {
        if let Ok(Some(v)) = m.try_get_one::<Value>(p.key) {
            values.set(p, *v);
        }
    }
    values
}

impl clap::FromArgMatches for ProtocolFlags {
    fn from_arg_matches(m: &ArgMatches) -> Result<Self, clap::Error> {
        Ok(Self { values: read(m, &PARAMETERS) })
    }

    fn update_from_arg_matches(&mut self, m: &ArgMatches) -> Result<(), clap::Error> {
        for (p, v) in read(m, &PARAMETERS).iter() {
            self.values.set(p, v);
        }
        Ok(())
    }
}

impl clap::Args for ProtocolFlags {
    fn augment_args(cmd: Command) -> Command {
        augment(cmd, &PARAMETERS)
    }

    fn augment_args_for_update(cmd: Command) -> Command {
        augment(cmd, &PARAMETERS)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tawdi::parameter::Setup;

    const BATCH_SIZE: Parameter = tawdi::parameter::UNLISTED_BATCH_SIZE;

    fn registry() -> Vec<&'static Parameter> {
        PARAMETERS.iter().copied().chain([&BATCH_SIZE]).collect()
    }

    #[test]
    fn a_parameter_added_to_the_registry_is_a_flag_with_its_help_domain_and_check() {
        let cmd = || augment(Command::new("reproduce").arg(Arg::new(SWEEP).long("sweep")), &registry());
        let help = cmd().render_long_help().to_string();
        assert!(help.contains("--batch-size <N>"), "{help}");
        assert!(help.contains("Minibatch size of the policy update. Range [1, 4096]."), "{help}");
        let m = cmd().try_get_matches_from(["reproduce", "--batch-size", "64", "--iterations", "3"]).unwrap();
        let values = read(&m, &registry());
        let mut setup = Setup::for_task(tawdi::TaskKind::Reaching);
        values.apply(&mut setup).unwrap();
        assert_eq!((setup.config.policy.batch_size, setup.config.iterations), (64, 3));
        let e = cmd().try_get_matches_from(["reproduce", "--batch-size", "0"]).unwrap_err().to_string();
        assert!(e.contains("0 is out of range: at least 1"), "{e}");
        let e = cmd().try_get_matches_from(["reproduce", "--batch-size", "8", "--sweep", "f"]).unwrap_err();
        assert_eq!(e.kind(), clap::error::ErrorKind::ArgumentConflict, "{e}");
    }

    #[test]
    fn every_registry_flag_parses_its_default_and_refuses_a_value_past_its_bound() {
        let cmd = || augment(Command::new("reproduce"), &PARAMETERS);
        let defaults = Setup::for_task(tawdi::TaskKind::Excavation);
        for p in PARAMETERS {
            let v = (p.get)(&defaults).to_string();
            let m = cmd().try_get_matches_from(["reproduce", &format!("--{}", p.flag), &v]).unwrap();
            assert_eq!(read(&m, &PARAMETERS).get(p), Some((p.get)(&defaults)), "{p}");
            let past = format!("{}", p.range.max * 2.0);
            let e = cmd().try_get_matches_from(["reproduce", &format!("--{}", p.flag), &past]).unwrap_err();
            assert!(e.to_string().contains(p.range.why), "{p}: {e}");
        }
    }
}
