//! Outputs: VTK frames and their ParaView collection, CSV time series.

mod series;
mod vtk;

pub use series::SeriesWriter;
pub use vtk::{write_vtu, PvdWriter};
