//! The numbers of Chen et al. 2023 that `reproduce` stands beside ours (Tables 2-7, as
//! restated in `../shared/paper/NOTES.md`). Lengths in millimetres and times in seconds, as
//! printed in the paper; the times are MATLAB's on an unstated machine.

/// One experiment of the paper's Section 4.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperExperiment {
    /// The paper's table of joint angle increment and path length.
    pub metrics_table: &'static str,
    /// The paper's table of run times.
    pub times_table: &'static str,
    /// The table of positions and configurations.
    pub setup_table: &'static str,
    /// Tool start position (mm).
    pub start_mm: [f64; 3],
    /// Tool target position (mm).
    pub goal_mm: [f64; 3],
    /// Improved APF: joint angle increment (rad) and end-effector path length (mm).
    pub improved: PaperMetrics,
    /// Genetic algorithm: the same.
    pub genetic: PaperMetrics,
    /// Run times (s) by planner name (ours): improved, Cartesian, sampling, numerical.
    pub times_s: [(&'static str, f64); 4],
}

/// A row of Table 3 or 6.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperMetrics {
    /// Joint angle increment, rad.
    pub joint_increment_rad: f64,
    /// End-effector path length, mm.
    pub path_length_mm: f64,
}

/// The sphere experiment (Tables 2, 3, 4).
pub const SPHERE: PaperExperiment = PaperExperiment {
    metrics_table: "Table 3",
    times_table: "Table 4",
    setup_table: "Table 2",
    start_mm: [590.0, -131.0, 112.0],
    goal_mm: [104.0, -600.0, 120.0],
    improved: PaperMetrics {
        joint_increment_rad: 2.9510,
        path_length_mm: 880.6657,
    },
    genetic: PaperMetrics {
        joint_increment_rad: 10.8894,
        path_length_mm: 895.9892,
    },
    times_s: [
        ("improved-apf", 0.3558),
        ("cartesian-apf", 8.8696),
        ("sampling-apf", 260.3108),
        ("numerical-apf", 6.2696),
    ],
};

/// The beam experiment (Tables 5, 6, 7).
pub const BEAM: PaperExperiment = PaperExperiment {
    metrics_table: "Table 6",
    times_table: "Table 7",
    setup_table: "Table 5",
    start_mm: [590.0, -131.0, 110.0],
    goal_mm: [104.0, -600.0, 160.0],
    improved: PaperMetrics {
        joint_increment_rad: 4.1690,
        path_length_mm: 1246.6496,
    },
    genetic: PaperMetrics {
        joint_increment_rad: 10.1739,
        path_length_mm: 838.3892,
    },
    times_s: [
        ("improved-apf", 0.3912),
        ("cartesian-apf", 9.7521),
        ("sampling-apf", 286.2102),
        ("numerical-apf", 6.8694),
    ],
};

impl PaperExperiment {
    /// The paper's run time of `planner`, if the paper gives one.
    pub fn time_s(&self, planner: &str) -> Option<f64> {
        self.times_s
            .iter()
            .find(|(p, _)| *p == planner)
            .map(|(_, t)| *t)
    }

    /// The paper's Table 3/6 row of `planner`, if it has one.
    pub fn metrics(&self, planner: &str) -> Option<PaperMetrics> {
        match planner {
            "improved-apf" => Some(self.improved),
            "genetic" => Some(self.genetic),
            _ => None,
        }
    }
}
