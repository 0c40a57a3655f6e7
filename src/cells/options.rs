//! The `[cells]` section: the cell lifecycle (removal, merging, creation) and how cell areas
//! are kept (docs/model.md §8.5, §9).

use serde::{Deserialize, Serialize};

/// The cell lifecycle (docs/model.md §9).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct CellsConfig {
    /// A cell with h at or below this has lost its ice and is removed, m **[choice]** 1e-3.
    pub remove_h_m: f64,
    /// A cell with A at or below this has lost its ice and is removed **[choice]** 1e-3.
    pub remove_a: f64,
    /// Merge pairs of cells closer than `domain.merge_distance_m` (0.4Δx) once per full step.
    pub merge: bool,
    /// How a merged cell's state is made.
    pub merge_rule: MergeRule,
    /// Create new cells at the initial lattice sites farther than `create_distance_m` from
    /// every cell and coastal point, where open water freezes (f(0) > 0; needs a thermodynamics
    /// law with a growth rate).
    pub create: bool,
    /// Distance to the nearest cell or coastal point beyond which a site gets a new cell, m
    /// **[choice]** (default 0.75Δx).
    pub create_distance_m: Option<f64>,
    /// A site gets a new cell only where the SPH number density Σ Δx² W(r_k) of the cells (and
    /// Σ a_c W of the coastal points) is at most this **[choice]** (default 0.9; the initial
    /// lattice sums to about 1, and 1.1 or more is docs/model.md §9's distance rule alone). A sheared,
    /// disordered pack at the initial density has gaps wider than 0.75Δx; filling them drives
    /// the cell count up without bound. At L = 1.5Δx a cleared 3 × 3 block scores about 0.26 at
    /// its centre and 0.54 at its corners, one cell pushed 0.8Δx off its site leaves 0.97, and
    /// a pack thinned to a spacing s scores (Δx/s)², so creation keeps the density near 0.9.
    pub create_max_density: f64,
    /// Mean thickness of a new cell, m (Table 1 h_0: 0.1).
    pub h_new_m: f64,
    /// Compactness of a new cell **[choice]** 1 (option h_new/h_lead = 0.2).
    pub a_new: f64,
    /// How cell areas are kept (docs/model.md §8.5).
    pub areas: AreaUpdate,
}

/// How cell areas are kept (docs/model.md §8.5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AreaUpdate {
    /// By the divergence alone, da/dt = aD (the default until the Voronoi reset is measured).
    #[default]
    Divergence,
    /// Reset every full step to the Voronoi polygon of each cell among all generators (cells
    /// and coastal points), clipped to the domain and capped at 2Δx²; h and A are kept (the
    /// paper's literal reading).
    Voronoi,
    /// The Voronoi reset, with h and A rescaled so a·h and a·A are kept.
    VoronoiConserving,
}

impl Default for CellsConfig {
    fn default() -> Self {
        Self {
            remove_h_m: 1e-3,
            remove_a: 1e-3,
            merge: true,
            merge_rule: MergeRule::default(),
            create: true,
            create_distance_m: None,
            create_max_density: 0.9,
            h_new_m: 0.1,
            a_new: 1.0,
            areas: AreaUpdate::default(),
        }
    }
}

/// The state of a merged cell (docs/model.md §9).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MergeRule {
    /// Area-weighted position, h and A, volume-weighted (a·h) velocity, a = a₁ + a₂: conserves
    /// area, volume, ice area and momentum (the recommended option of docs/model.md §9).
    #[default]
    Conserving,
    /// The paper's literal arithmetic means of position, velocity, h and A, a = a₁ + a₂
    /// (does not conserve volume when the areas differ).
    Mean,
}
