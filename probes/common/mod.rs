//! Shared by the m* probes: a shipped sweep by name, its grid, its
//! prepared plant, and one design per m* LP of the grid.

use qsweep::batch::grid::Grid;
use qsweep::batch::runner::prepare;
use qsweep::core::design::PreparedPlant;
use qsweep::spec::DesignSpec;

/// `sweeps/NAME.toml` (NAME the first argument, mass_spring without one):
/// its grid, prepared plant and [`Grid::limit_representatives`].
pub fn limit_lps_of_named_sweep() -> (Grid, PreparedPlant, Vec<u64>) {
    let name = std::env::args().nth(1).unwrap_or("mass_spring".into());
    let spec = DesignSpec::from_file(std::path::Path::new(&format!("sweeps/{name}.toml"))).unwrap();
    let grid = Grid::new(&spec, 10_000_000).unwrap();
    let prep = prepare(&spec, &grid).unwrap();
    let ids = grid.limit_representatives();
    (grid, prep, ids)
}
