//! Outputs: VTK frames and their ParaView collection, CSV time series. (The PNG plots and
//! particle maps of the validation studies are in `alesph-validate`.)

mod series;
mod vtk;

pub use series::SeriesWriter;
pub use vtk::{write_pvtu, write_vtu, PvdWriter};
