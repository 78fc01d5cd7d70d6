//! `sightline cloud SCENE --frame N --out x.ply`: the depth of one frame back-projected (seed 003
//! Eq. 2) and moved into the robot base frame, coloured from the color camera.

use crate::dataset::{SceneInput, base_cloud};
use anyhow::Result;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    input: SceneInput,
    /// Frame index.
    #[arg(long, default_value_t = 0)]
    frame: usize,
    /// Output PLY file.
    #[arg(long)]
    out: PathBuf,
}

pub fn run(args: Args) -> Result<()> {
    let dataset = args.input.open()?;
    let (frame, cloud) = base_cloud(&dataset, args.frame)?;
    let camera_from_base = frame.base_from_camera.inverse();
    let colour = |p: &nalgebra::Point3<f32>| -> [u8; 3] {
        let in_camera = camera_from_base.transform_point(&p.cast::<f64>());
        match frame.rig.color.project(&in_camera) {
            Some(px) if frame.rig.color.contains(&px) => {
                frame.color.get_pixel(px.x.round().max(0.0) as u32, px.y.round().max(0.0) as u32).0
            }
            _ => [128, 128, 128],
        }
    };
    let points: Vec<([f32; 3], [u8; 3])> = cloud.valid_points().map(|p| ([p.x, p.y, p.z], colour(p))).collect();
    crate::ply::write_ply(&args.out, &points)?;
    println!("wrote {} points (base frame) to {}", points.len(), args.out.display());
    Ok(())
}
