//! Outputs: VTK frames and their ParaView collection, CSV time series, PNG line plots and
//! particle maps.

mod map;
mod plot;
mod series;
mod vtk;

pub use map::{write_map, Map};
pub use plot::{write_png, Curve, Plot};
pub use series::SeriesWriter;
pub use vtk::{write_vtu, PvdWriter};
