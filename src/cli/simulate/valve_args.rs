//! The valve selection the subcommands share (`simulate`, `analyze`, `plot`): a preset, a flow
//! model and `--set` overrides, validated into one [`ValveParams`].

use clap::builder::TypedValueParser;
use strum::VariantNames;

use super::Error;
use crate::model::{check_stability, FlowModel, ValveParams, DEFAULT_PRESET, PRESETS};

/// Valve selection shared by the CLI subcommands: preset, flow model and `--set` overrides.
#[derive(Debug, Clone, clap::Args)]
pub struct ValveArgs {
    /// Parameter preset.
    #[arg(long, default_value = DEFAULT_PRESET, value_name = "P",
          value_parser = clap::builder::PossibleValuesParser::new(PRESETS))]
    pub preset: String,
    /// Override one parameter, validated against its unit and range (repeatable; applied in
    /// order, after `--flow-model`).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
    /// Flow model per metering edge (default: the preset's).
    #[arg(long, value_name = "M", value_parser = clap::builder::PossibleValuesParser::new(FlowModel::VARIANTS)
              .try_map(|s| s.parse::<FlowModel>()))]
    pub flow_model: Option<FlowModel>,
}

impl ValveArgs {
    /// The validated parameter set these arguments describe.
    pub fn params(&self) -> Result<ValveParams, Error> {
        let mut params = ValveParams::preset(&self.preset).map_err(Error::Preset)?;
        if let Some(model) = self.flow_model {
            params.flow_model = model;
        }
        for arg in &self.set {
            let (name, value) = arg
                .split_once('=')
                .ok_or_else(|| Error::SetSyntax(arg.clone()))?;
            params
                .set_str(name.trim(), value)
                .map_err(|source| Error::Set {
                    arg: arg.clone(),
                    source,
                })?;
        }
        check_stability(&params)?;
        Ok(params)
    }
}
