//! `sightline info SCENE`.

use crate::dataset::SceneInput;
use anyhow::Result;
use std::collections::BTreeMap;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    input: SceneInput,
}

pub fn run(args: Args) -> Result<()> {
    let dataset = args.input.open()?;
    println!("scene       {}", args.input.scene.display());
    println!("frames      {}", dataset.len());
    if dataset.is_empty() {
        return Ok(());
    }
    let frame = dataset.frame(0)?;
    let c = &frame.rig.color;
    println!(
        "color       {}x{}  fx {:.1} fy {:.1} cx {:.1} cy {:.1}  hfov {:.1}°",
        c.width,
        c.height,
        c.fx,
        c.fy,
        c.cx,
        c.cy,
        c.hfov_deg()
    );
    match (&frame.rig.depth, &frame.depth) {
        (Some(d), Some(depth)) => {
            let sorted = depth.sorted_valid();
            let pick =
                |p: f64| sorted.get(((sorted.len().max(1) - 1) as f64 * p) as usize).copied().unwrap_or(f32::NAN);
            println!("depth       {}x{}  fx {:.1} fy {:.1} hfov {:.1}°", d.width, d.height, d.fx, d.fy, d.hfov_deg());
            println!(
                "frame 0     invalid {:.1} %  depth p1/p50/p99 {:.3} / {:.3} / {:.3} m",
                100.0 * depth.invalid_fraction(),
                pick(0.01),
                pick(0.5),
                pick(0.99)
            );
            let t = frame.rig.color_from_depth.translation();
            println!("color_from_depth  t = ({:.4}, {:.4}, {:.4}) m", t.x, t.y, t.z);
        }
        _ => println!("depth       none (2D camera)"),
    }
    let t = frame.base_from_camera.translation();
    println!("base_from_camera  t = ({:.4}, {:.4}, {:.4}) m", t.x, t.y, t.z);
    let mut classes: BTreeMap<String, usize> = BTreeMap::new();
    for i in 0..dataset.len() {
        for object in dataset.ground_truth(i)? {
            *classes.entry(object.class.clone()).or_default() += 1;
        }
    }
    if classes.is_empty() {
        println!("ground truth  none");
    }
    for (class, count) in classes {
        println!("ground truth  {class}: {count} over all frames");
    }
    Ok(())
}
