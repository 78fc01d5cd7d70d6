//! Renders one frame of a cell into a folder: `cargo run --release --example render_cell -- labware OUT_DIR [key=value…]`.
use sightline_sim::{CellKind, render_cell};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let cell: CellKind = args.first().map(String::as_str).unwrap_or("labware").parse()?;
    let out = std::path::PathBuf::from(args.get(1).map(String::as_str).unwrap_or("/tmp/sim"));
    let overrides: Vec<(String, String)> =
        args.iter().skip(2).filter_map(|a| a.split_once('=').map(|(k, v)| (k.to_string(), v.to_string()))).collect();
    std::fs::create_dir_all(&out)?;
    let start = std::time::Instant::now();
    let (frame, gt) = render_cell(cell, 1, 0, &overrides)?;
    println!("first frame (textures built) in {:.3} s", start.elapsed().as_secs_f64());
    let start = std::time::Instant::now();
    let _ = render_cell(cell, 1, 1, &overrides)?;
    println!("second frame in {:.3} s", start.elapsed().as_secs_f64());
    frame.color.save(out.join("color.png"))?;
    if let Some(depth) = &frame.depth {
        let (w, h) = (depth.width(), depth.height());
        let img = image::GrayImage::from_fn(w, h, |u, v| {
            image::Luma([depth.get(u, v).map(|z| (255.0 - z * 60.0).clamp(1.0, 255.0) as u8).unwrap_or(0)])
        });
        img.save(out.join("depth.png"))?;
        println!("depth invalid fraction {:.3}", depth.invalid_fraction());
    }
    std::fs::write(out.join("gt.json"), serde_json::to_string_pretty(&gt)?)?;
    println!("{} ground-truth objects", gt.len());
    Ok(())
}
