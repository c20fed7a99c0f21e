//! The underwater evaluation's inputs and outputs: the photos under the paths given, their
//! gesture labels from landmark CSVs, and the files written (underwater.json, underwater.csv,
//! report.md, and contact sheets of the first photo under every water type and range, as the
//! camera would see it and as the conditioning leaves it).

use super::evaluate::{self, Evaluation};
use super::{render, UnderwaterError, View, Water};
use diversign_core::files::{write_new, OutputError};
use diversign_core::image::RgbImage;
use std::path::{Path, PathBuf};

/// Why the evaluation's inputs could not be read or its outputs written.
#[derive(Debug, thiserror::Error)]
pub enum OutputsError {
    /// A landmark CSV.
    #[error(transparent)]
    Recognize(#[from] diversign_recognize::RecognizeError),
    /// Writing an output.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// A view's parameters.
    #[error(transparent)]
    View(#[from] UnderwaterError),
    /// Encoding an image, or a path that is not there.
    #[error("{0}")]
    Other(String),
}

/// Image files under `paths` (folders searched), in name order; none is an error.
pub fn photo_files(paths: &[PathBuf]) -> Result<Vec<PathBuf>, OutputsError> {
    let out = diversign_media::image::find(paths).map_err(|e| OutputsError::Other(e.to_string()))?;
    if out.is_empty() {
        let list: Vec<String> = paths.iter().map(|p| p.display().to_string()).collect();
        return Err(OutputsError::Other(format!("no .jpg, .jpeg or .png photos in {}", list.join(", "))));
    }
    Ok(out)
}

/// The photos under `paths` (see [`photo_files`]), decoded, each with its label from the
/// landmark CSVs `labels` (see [`labels_for`]).
pub fn photos(paths: &[PathBuf], labels: &[PathBuf]) -> Result<Vec<super::evaluate::Photo>, OutputsError> {
    let files = photo_files(paths)?;
    let labels = labels_for(&files, labels)?;
    let mut photos = Vec::new();
    for (f, label) in files.iter().zip(labels) {
        let image = diversign_media::image::open(f).map_err(|e| OutputsError::Other(e.to_string()))?;
        photos.push(super::evaluate::Photo { name: f.display().to_string(), image, label });
    }
    Ok(photos)
}

/// Gesture labels by photo: each landmark row's `group` (source/file, e.g. `sparrow/peace/0.jpg`)
/// or its file part, the longest matching the end of the photo's path.
pub fn labels_for(files: &[PathBuf], csvs: &[PathBuf]) -> Result<Vec<Option<String>>, OutputsError> {
    let mut keys: Vec<(String, String)> = Vec::new();
    for c in csvs {
        for s in diversign_recognize::read_samples(c)? {
            let Some(l) = s.label else { continue };
            let file = s.group.split_once('/').map(|(_, f)| f.to_string()).unwrap_or_default();
            keys.push((s.group.clone(), l.clone()));
            if !file.is_empty() {
                keys.push((file, l));
            }
        }
    }
    Ok(files
        .iter()
        .map(|f| {
            let path = f.to_string_lossy().replace('\\', "/");
            keys.iter()
                .filter(|(k, _)| !k.is_empty() && (path == *k || path.ends_with(&format!("/{k}"))))
                .max_by_key(|(k, _)| k.len())
                .map(|(_, l)| l.clone())
        })
        .collect())
}

/// The evaluation as CSV, the main table's rows, then the ablations', then the departures'.
pub fn csv(e: &Evaluation) -> String {
    let mut csv = String::from("table,view,water,range_m,variant,land_hands,found,found_rate,error_median_px,error_p90_px,gesture_land,gesture_view,gesture_wrong,gesture_vs_land,hand_free_scenes,hand_free_land,hand_free_view,conditioned,views\n");
    let num = |v: Option<f64>| v.map(|v| format!("{v:.3}")).unwrap_or_default();
    for (t, rows) in [("main", &e.rows), ("ablation", &e.ablations), ("departure", &e.departures)] {
        for r in rows.iter() {
            csv.push_str(&format!(
                "{t},\"{}\",{},{},\"{}\",{},{},{:.4},{},{},{},{},{},{:.4},{},{},{},{},{}\n",
                r.view,
                r.water,
                r.range_m,
                r.variant,
                r.land_hands,
                r.found,
                r.found_rate,
                num(r.error_median_px),
                num(r.error_p90_px),
                r.gesture_land,
                r.gesture_view,
                r.gesture_wrong,
                r.gesture_vs_land,
                r.hand_free_scenes,
                r.hand_free_land,
                r.hand_free_view,
                r.conditioned,
                r.views
            ));
        }
    }
    csv
}

/// What the outputs show besides the evaluation: the first photo under these views.
pub struct Sheets<'a> {
    /// The first photo.
    pub photo: Option<&'a RgbImage>,
    /// Water types (the sheets' rows).
    pub waters: &'a [Water],
    /// Ranges, metres (the sheets' columns).
    pub ranges: &'a [f32],
    /// The view at a water type and range.
    pub view: &'a dyn Fn(Water, f32) -> Result<View, UnderwaterError>,
}

/// Writes underwater.json, underwater.csv, views.jpg, views-auto.jpg and report.md into `dir`
/// (files of an earlier evaluation replaced only if `force`).
pub fn write(dir: &Path, e: &Evaluation, sheets: &Sheets, force: bool) -> Result<(), OutputsError> {
    let json = serde_json::to_string_pretty(e).map_err(|e| OutputsError::Other(e.to_string()))?;
    write_new(&dir.join("underwater.json"), json.as_bytes(), force)?;
    write_new(&dir.join("underwater.csv"), csv(e).as_bytes(), force)?;
    if let Some(p) = sheets.photo {
        let mut views = Vec::new();
        let mut conditioned = Vec::new();
        let mut c = diversign_enhance::Conditioner::new(diversign_enhance::Mode::Auto);
        for &w in sheets.waters {
            for &r in sheets.ranges {
                let v = render(p, &(sheets.view)(w, r)?)?;
                conditioned.push(c.condition(&v).cloned().unwrap_or_else(|| v.clone()));
                views.push(v);
            }
        }
        for (name, imgs) in [("views.jpg", &views), ("views-auto.jpg", &conditioned)] {
            let refs: Vec<&RgbImage> = imgs.iter().collect();
            let sheet = super::contact_sheet(&refs, sheets.ranges.len(), 200);
            let jpg = diversign_media::annotate::encode_jpeg(&sheet, 85)
                .map_err(|e| OutputsError::Other(format!("{name}: {e}")))?;
            write_new(&dir.join(name), &jpg, force)?;
        }
    }
    let list = |v: Vec<String>| v.join(", ");
    let md = format!(
        "{}\n![The first photo under each water type (rows: {}) at each range (columns: {} m), as the camera would see it](views.jpg)\n\n![The same views as `--enhance auto` conditions them](views-auto.jpg)\n",
        evaluate::markdown(e),
        list(sheets.waters.iter().map(|w| w.to_string()).collect()),
        list(sheets.ranges.iter().map(|r| r.to_string()).collect())
    );
    write_new(&dir.join("report.md"), md.as_bytes(), force)?;
    Ok(())
}

/// `underwater render`: each image as `view` into `dir` as `STEM-WATER-RANGEm.png` (replaced
/// only if `force`); two inputs that would be written to one name are refused before that one is
/// written. `wrote` hears each file written.
pub fn render_files(
    images: &[PathBuf],
    view: &View,
    dir: &Path,
    force: bool,
    wrote: &mut dyn FnMut(&Path),
) -> Result<(), OutputsError> {
    let mut names = std::collections::HashSet::new();
    for p in images {
        let stem = p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "image".into());
        let out = dir.join(format!("{stem}-{}-{}m.png", view.water, view.range_m));
        if !names.insert(out.clone()) {
            return Err(OutputsError::Other(format!(
                "{}: two inputs would both be written to {}",
                p.display(),
                out.display()
            )));
        }
        let img = diversign_media::image::open(p).map_err(|e| OutputsError::Other(e.to_string()))?;
        let png = diversign_media::annotate::encode_png(&render(&img, view)?)
            .map_err(|e| OutputsError::Other(format!("{}: {e}", out.display())))?;
        write_new(&out, &png, force)?;
        wrote(&out);
    }
    Ok(())
}
