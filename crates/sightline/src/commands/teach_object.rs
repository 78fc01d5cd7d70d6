//! `sightline teach object --stl F.stl --poi X,Y,Z [--name N] --catalog C.json`: the paper's
//! offline step for belt parts (seed 002): the part's stable resting poses from its CAD model,
//! ranked by how likely a dropped part ends in them, with the height of its point of interest in
//! each (`sightline-cad`), written into a belt catalog and printed as a table.

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use sightline_cad::{ClassOptions, Mesh, stable_poses};
use sightline_geometry::{Point3, RigidTransform};
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The part's CAD mesh (binary or ASCII STL).
    #[arg(long)]
    stl: PathBuf,
    /// Point of interest in the STL's frame and units: `X,Y,Z`.
    #[arg(long)]
    poi: String,
    /// Object name (the STL's file stem when not given).
    #[arg(long)]
    name: Option<String>,
    /// Belt catalog (JSON), created or extended.
    #[arg(long)]
    catalog: PathBuf,
    /// Length unit of the STL, recorded in the catalog (an STL does not say).
    #[arg(long, default_value = "mm")]
    units: String,
    /// Stable facets sharing an edge with normals at most this far apart (degrees) are one rest:
    /// about the tessellation's angular step for curved surfaces exported as facets; 0 = by
    /// symmetry alone.
    #[arg(long, default_value_t = 0.0)]
    rocking_deg: f64,
    /// Replace the object if the catalog has it already (refused otherwise).
    #[arg(long)]
    replace: bool,
}

/// A belt catalog: the parts a belt application knows.
#[derive(Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BeltCatalog {
    /// The parts, in the order taught.
    pub objects: Vec<CatalogObject>,
}

/// One part: its CAD, point of interest and pose classes, most probable first.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CatalogObject {
    /// Object name.
    pub name: String,
    /// The STL it was taught from.
    pub stl: PathBuf,
    /// Length unit of every figure of the entry.
    pub units: String,
    /// Point of interest, object frame.
    pub poi: [f64; 3],
    /// Centre of mass (uniform density), object frame.
    pub centre_of_mass: [f64; 3],
    /// The rocking angle the classes were merged with, degrees.
    pub rocking_deg: f64,
    /// The pose classes, most probable first.
    pub poses: Vec<CatalogPose>,
}

/// One pose class of a part.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CatalogPose {
    /// 1 for the most probable.
    pub rank: usize,
    /// Quasi-static probability of a dropped part ending in this class.
    pub probability: f64,
    /// Height of the POI above the belt (the representative pose's).
    pub poi_height: f64,
    /// Lowest and highest POI height among the class's poses.
    pub poi_height_range: [f64; 2],
    /// Height of the centre of mass above the belt.
    pub com_height: f64,
    /// Distance from the projected centre of mass to the nearest edge of the resting facet.
    pub margin: f64,
    /// Outward normal of the resting facet, object frame.
    pub down: [f64; 3],
    /// Belt frame (z up, belt at z = 0, centre of mass above the origin) from object frame.
    pub belt_from_object: RigidTransform,
    /// How many stable poses the class holds.
    pub members: usize,
}

/// `X,Y,Z` as a point, naming the flag on error.
fn parse_poi(text: &str) -> Result<Point3> {
    let values: Vec<f64> = text
        .split(',')
        .map(|s| s.trim().parse::<f64>().ok().filter(|v| v.is_finite()))
        .collect::<Option<_>>()
        .with_context(|| format!("--poi {text:?}: expected three finite numbers X,Y,Z"))?;
    match values[..] {
        [x, y, z] => Ok(Point3::new(x, y, z)),
        _ => bail!("--poi {text:?}: expected three numbers X,Y,Z, got {}", values.len()),
    }
}

/// Teaches the part into the catalog file (module doc) and prints its pose table.
pub fn run(args: Args) -> Result<()> {
    let poi = parse_poi(&args.poi)?;
    let name = match &args.name {
        Some(name) => name.clone(),
        None => args.stl.file_stem().context("--stl has no file name")?.to_string_lossy().into_owned(),
    };
    let mut catalog = read_catalog(&args.catalog)?;
    if catalog.objects.iter().any(|o| o.name == name) && !args.replace {
        bail!("{}: the catalog has {name:?} already; give --replace to teach it anew", args.catalog.display());
    }
    let mesh = Mesh::read_stl(&args.stl)?;
    let options = ClassOptions { rocking_deg: args.rocking_deg, ..Default::default() };
    let result = stable_poses(&mesh, Some(poi), &options).with_context(|| format!("teaching {name}"))?;
    let poses: Vec<CatalogPose> = result
        .classes
        .iter()
        .enumerate()
        .map(|(k, class)| {
            let r = &class.representative;
            let poi_height = r.poi_height.unwrap_or(f64::NAN);
            CatalogPose {
                rank: k + 1,
                probability: class.probability,
                poi_height,
                poi_height_range: class.poi_height_range.unwrap_or([poi_height; 2]),
                com_height: r.com_height,
                margin: r.margin,
                down: [r.down.x, r.down.y, r.down.z],
                belt_from_object: r.belt_from_object,
                members: class.members.len(),
            }
        })
        .collect();
    let c = result.centre_of_mass;
    let object = CatalogObject {
        name: name.clone(),
        stl: args.stl.clone(),
        units: args.units.clone(),
        poi: [poi.x, poi.y, poi.z],
        centre_of_mass: [c.x, c.y, c.z],
        rocking_deg: args.rocking_deg,
        poses,
    };
    println!(
        "{name}: {} stable poses in {} classes (centre of mass {:.3?} {})",
        result.poses.len(),
        object.poses.len(),
        object.centre_of_mass,
        args.units
    );
    println!(
        "rank  probability  POI height ({u})  range ({u})          COM height  margin  members  down",
        u = args.units
    );
    for p in &object.poses {
        println!(
            "{:>4}  {:>11.4}  {:>14.4}  {:>9.4}–{:<9.4}  {:>10.4}  {:>6.4}  {:>7}  [{:.3}, {:.3}, {:.3}]",
            p.rank,
            p.probability,
            p.poi_height,
            p.poi_height_range[0],
            p.poi_height_range[1],
            p.com_height,
            p.margin,
            p.members,
            p.down[0],
            p.down[1],
            p.down[2]
        );
    }
    catalog.objects.retain(|o| o.name != name);
    catalog.objects.push(object);
    let text = serde_json::to_string_pretty(&catalog)?;
    std::fs::write(&args.catalog, text + "\n").with_context(|| format!("writing {}", args.catalog.display()))?;
    println!("taught {name} into {}; the catalog holds {} objects", args.catalog.display(), catalog.objects.len());
    Ok(())
}

/// The catalog in `path`, or an empty one when the file does not exist.
fn read_catalog(path: &Path) -> Result<BeltCatalog> {
    if !path.exists() {
        return Ok(BeltCatalog::default());
    }
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poi_parses_three_finite_numbers_only() {
        assert_eq!(parse_poi("-20, 0,0.5").unwrap(), Point3::new(-20.0, 0.0, 0.5));
        for bad in ["1,2", "1,2,3,4", "1,x,3", "1,NaN,3", ""] {
            let err = parse_poi(bad).unwrap_err().to_string();
            assert!(err.contains("--poi"), "{bad:?}: {err}");
        }
    }

    #[test]
    fn teaches_the_simulators_shaver_into_a_catalog() {
        let dir = tempfile::tempdir().unwrap();
        sightline_sim::cells::write_shaver(dir.path()).unwrap();
        let catalog = dir.path().join("belt.json");
        let args = |replace| Args {
            stl: dir.path().join("shaver.stl"),
            poi: "-20,0,0".into(),
            name: None,
            catalog: catalog.clone(),
            units: "mm".into(),
            rocking_deg: 10.0,
            replace,
        };
        run(args(false)).unwrap();
        let taught = read_catalog(&catalog).unwrap();
        assert_eq!(taught.objects.len(), 1);
        let shaver = &taught.objects[0];
        assert_eq!(shaver.name, "shaver");
        let mut heights: Vec<f64> = shaver.poses.iter().map(|p| p.poi_height).collect();
        heights.sort_by(f64::total_cmp);
        assert_eq!(heights.len(), 3);
        for (got, want) in heights.iter().zip([4.5, 6.5, 8.5]) {
            assert!((got - want).abs() <= 0.05, "POI heights {heights:?}");
        }
        let err = run(args(false)).unwrap_err().to_string();
        assert!(err.contains("--replace"), "{err}");
        run(args(true)).unwrap();
        assert_eq!(read_catalog(&catalog).unwrap().objects.len(), 1);
    }
}
