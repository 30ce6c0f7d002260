//! The BSDS ground truth as users have it: a MATLAB file with a variable `groundTruth`, a cell
//! of structs (one per annotator) whose `Boundaries` field is the human boundary map.

use crate::map::BinaryMap;
use matfile::{MatError, Value};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Why a ground-truth file could not be used.
#[derive(Debug, Error)]
pub enum GroundTruthError {
    /// The file is not a readable `.mat` file.
    #[error("{path}: {source}")]
    Mat {
        /// The ground-truth file.
        path: PathBuf,
        /// What the `.mat` reader said.
        source: MatError,
    },
    /// The file is a `.mat` file but not laid out as BSDS ground truth.
    #[error("{path}: {what}")]
    Layout {
        /// The ground-truth file.
        path: PathBuf,
        /// What is not as BSDS lays it out.
        what: String,
    },
}

/// The `Boundaries` maps of every annotator in a BSDS `groundTruth` file.
pub fn load_ground_truth(path: &Path) -> Result<Vec<BinaryMap>, GroundTruthError> {
    let layout = |what: String| GroundTruthError::Layout { path: path.to_path_buf(), what };
    let file = matfile::read_file(path).map_err(|source| GroundTruthError::Mat { path: path.to_path_buf(), source })?;
    let names = || file.variables.iter().map(|(n, _)| n.as_str()).collect::<Vec<_>>().join(", ");
    let gt =
        file.get("groundTruth").ok_or_else(|| layout(format!("no variable `groundTruth` (found: {})", names())))?;
    let Value::Cell { items, .. } = gt else {
        return Err(layout(format!("`groundTruth` is a {}, expected a 1xK cell of structs", gt.describe())));
    };
    if items.is_empty() {
        return Err(layout("`groundTruth` is an empty cell: no annotator".into()));
    }
    let mut maps = Vec::with_capacity(items.len());
    for (k, item) in items.iter().enumerate() {
        let Value::Struct(s) = item else {
            return Err(layout(format!("groundTruth{{{}}} is a {}, expected a struct", k + 1, item.describe())));
        };
        let b = s.field(0, "Boundaries").ok_or_else(|| {
            layout(format!("groundTruth{{{}}} has no field `Boundaries` (fields: {})", k + 1, s.fields.join(", ")))
        })?;
        let Value::Numeric(a) = b else {
            return Err(layout(format!(
                "groundTruth{{{}}}.Boundaries is a {}, expected a 2-D numeric array",
                k + 1,
                b.describe()
            )));
        };
        let Some((rows, cols)) = a.shape2().filter(|&(r, c)| r > 0 && c > 0) else {
            return Err(layout(format!(
                "groundTruth{{{}}}.Boundaries is a {}, expected a 2-D non-empty array",
                k + 1,
                b.describe()
            )));
        };
        let mut m = BinaryMap::new(cols, rows);
        for r in 0..rows {
            for c in 0..cols {
                m.data[r * cols + c] = a.at(r, c) != 0.0;
            }
        }
        if let Some(first) = maps.first().map(|f: &BinaryMap| (f.width, f.height))
            && first != (cols, rows)
        {
            return Err(layout(format!(
                "groundTruth{{{}}}.Boundaries is {cols}x{rows}, annotator 1's is {}x{}",
                k + 1,
                first.0,
                first.1
            )));
        }
        maps.push(m);
    }
    Ok(maps)
}
