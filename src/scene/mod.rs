//! Scenes: the table (TOML in `scenes/`) and its specimen, parsed strictly, validated,
//! and resolved into one flat [`SceneParams`] in SI units whose field names are the JSON
//! keys of `bench scene show --json` and of `--set KEY=VALUE`.

mod error;
mod extends;
mod load;
mod params;
mod source;
mod validate;

pub use error::SceneError;
pub use extends::MAX_EXTENDS_DEPTH;
pub use load::{
    EMBEDDED_SCENES, EMBEDDED_SPECIMENS, apply_set, generated_specimen, load_scene, load_scene_text,
};
pub use params::{DacCoding, MechanicsStepper, SceneParams, SpecimenParams, ValveModel};
pub use source::SceneSource;
pub use validate::validate;
