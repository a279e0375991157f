//! The prepared plants of a grid: one per plant value (the axes that set
//! `plant.NAME`, [`Grid::plant_index`]), each shared by the designs of its
//! value (generalized plant, stabilizer, Markov data to the grid's longest
//! horizon, the margins' frequency data). Without plant axes: one.

use super::RunError;
use super::grid::Grid;
use crate::core::design::PreparedPlant;
use crate::spec::{DesignSpec, SpecError, core_error};

/// One [`PreparedPlant`] per plant value, in [`Grid::plant_index`] order.
#[derive(Debug)]
pub struct PreparedPlants {
    plants: Vec<PreparedPlant>,
}

impl PreparedPlants {
    /// Prepares every plant value of the grid (the file's plant when it
    /// has no plant axis). A plant value that cannot be read or stabilized
    /// is an input error naming the axis values.
    pub fn new(spec: &DesignSpec, grid: &Grid) -> Result<Self, RunError> {
        let samples = grid.samples_needed();
        let mut plants = Vec::with_capacity(grid.plant_count());
        for index in 0..grid.plant_count() {
            let values = grid.plant_values(index);
            let described = || {
                values
                    .iter()
                    .map(|(k, v)| format!("{} = {v}", k.key()))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            let plant = if values.is_empty() {
                spec.plant.clone()
            } else {
                spec.plant_with(&values).map_err(|e| {
                    SpecError::new(
                        &spec.file,
                        "sweep",
                        format!("the plant value {}: {}: {}", described(), e.key, e.message),
                    )
                })?
            };
            let prep =
                PreparedPlant::new(&plant, spec.stabilizer.clone(), samples).map_err(|e| {
                    let e = core_error(spec, &e);
                    if values.is_empty() {
                        e
                    } else {
                        SpecError::new(
                            &spec.file,
                            "sweep",
                            format!("the plant value {}: {}", described(), e.message),
                        )
                    }
                })?;
            plants.push(prep);
        }
        Ok(Self { plants })
    }

    /// The prepared plant of design `id`.
    pub fn of(&self, grid: &Grid, id: u64) -> &PreparedPlant {
        &self.plants[grid.plant_index(id)]
    }

    /// The prepared plant of the design with these axis values.
    pub fn at(&self, grid: &Grid, values: &[f64]) -> &PreparedPlant {
        &self.plants[grid.plant_index_at(values)]
    }

    /// The first plant value's (the file's plant without plant axes).
    pub fn first(&self) -> &PreparedPlant {
        &self.plants[0]
    }

    /// The number of plant values.
    pub fn len(&self) -> usize {
        self.plants.len()
    }

    /// Never: a grid has at least one plant value.
    pub fn is_empty(&self) -> bool {
        self.plants.is_empty()
    }
}
