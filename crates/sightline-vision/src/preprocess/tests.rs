use super::*;
use image::{Luma, Rgb};

fn gradient(w: u32, h: u32) -> GrayImage {
    GrayImage::from_fn(w, h, |x, y| Luma([((x * 3 + y) % 256) as u8]))
}

#[test]
fn brightness_contrast_is_affine_and_saturates() {
    let img = GrayImage::from_raw(4, 1, vec![0, 10, 100, 200]).expect("4 pixels");
    let out = brightness_contrast(&img, 2.0, -10.0).expect("ok");
    assert_eq!(out.as_raw(), &vec![0, 10, 190, 255]);
    let rgb = RgbImage::from_pixel(2, 2, Rgb([10, 20, 30]));
    assert_eq!(brightness_contrast(&rgb, 1.5, 5.0).expect("ok").get_pixel(1, 1).0, [20, 35, 50]);
    assert!(matches!(
        brightness_contrast(&img, f32::NAN, 0.0),
        Err(VisionError::InvalidParameter { name: "alpha", .. })
    ));
    assert_eq!(
        brightness_contrast(&GrayImage::new(0, 3), 1.0, 0.0),
        Err(VisionError::EmptyImage { width: 0, height: 3 })
    );
}

#[test]
fn equalize_is_monotone_and_spans_the_range() {
    // Low-contrast image: values 100..=131.
    let img = GrayImage::from_fn(64, 32, |x, y| Luma([100 + ((x + y) % 32) as u8]));
    let out = equalize(&img).expect("ok");
    let (mut lo, mut hi) = (255u8, 0u8);
    for (a, b) in img.iter().zip(out.iter()) {
        lo = lo.min(*b);
        hi = hi.max(*b);
        for (c, d) in img.iter().zip(out.iter()).step_by(97) {
            if a < c {
                assert!(b <= d, "not monotone: {a}->{b}, {c}->{d}");
            }
        }
    }
    assert_eq!((lo, hi), (0, 255));
    let flat = GrayImage::from_pixel(8, 8, Luma([77]));
    assert_eq!(equalize(&flat).expect("ok"), flat);
}

#[test]
fn clahe_raises_local_contrast_in_dark_and_bright_regions() {
    // Left half dark and low-contrast, right half bright and low-contrast.
    let img = GrayImage::from_fn(128, 64, |x, y| {
        let base = if x < 64 { 40 } else { 180 };
        Luma([base + ((x * 7 + y * 3) % 16) as u8])
    });
    let cfg = ClaheConfig { tiles_x: 4, tiles_y: 2, clip_limit: 4.0 };
    let out = clahe(&img, &cfg).expect("ok");
    assert_eq!(out.dimensions(), img.dimensions());
    let spread = |im: &GrayImage, x0: u32| {
        let v: Vec<f64> = (0..64)
            .flat_map(|y| (x0..x0 + 32).map(move |x| (x, y)))
            .map(|(x, y)| f64::from(im.get_pixel(x, y)[0]))
            .collect();
        let m = v.iter().sum::<f64>() / v.len() as f64;
        (v.iter().map(|a| (a - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
    };
    for x0 in [0, 96] {
        assert!(spread(&out, x0) > 2.0 * spread(&img, x0), "x0={x0}: {} vs {}", spread(&out, x0), spread(&img, x0));
    }
    let flat = GrayImage::from_pixel(40, 40, Luma([90]));
    let of = clahe(&flat, &cfg).expect("ok");
    let v0 = of.get_pixel(0, 0)[0];
    assert!(of.iter().all(|&v| v == v0), "constant input must give constant output");
    assert!(matches!(
        clahe(&flat, &ClaheConfig { tiles_x: 0, ..cfg }),
        Err(VisionError::InvalidParameter { name: "tiles_x", .. })
    ));
}

#[test]
fn clahe_single_tile_without_clip_is_a_monotone_global_map() {
    let img = gradient(50, 30);
    let out = clahe(&img, &ClaheConfig { tiles_x: 1, tiles_y: 1, clip_limit: 0.0 }).expect("ok");
    let mut map = [None::<u8>; 256];
    for (&a, &b) in img.iter().zip(out.iter()) {
        assert!(map[usize::from(a)].is_none_or(|m| m == b), "not a global map");
        map[usize::from(a)] = Some(b);
    }
    let defined: Vec<u8> = map.iter().flatten().copied().collect();
    assert!(defined.windows(2).all(|w| w[0] <= w[1]));
    assert_eq!(defined.last(), Some(&255));
}

#[test]
fn hsv_matches_known_values() {
    let cases: [([u8; 3], f32, f32, f32); 9] = [
        ([255, 0, 0], 0.0, 1.0, 1.0),
        ([0, 255, 0], 120.0, 1.0, 1.0),
        ([0, 0, 255], 240.0, 1.0, 1.0),
        ([255, 255, 0], 60.0, 1.0, 1.0),
        ([0, 255, 255], 180.0, 1.0, 1.0),
        ([255, 0, 255], 300.0, 1.0, 1.0),
        ([128, 128, 128], 0.0, 0.0, 128.0 / 255.0),
        ([255, 0, 128], 329.882_35, 1.0, 1.0),
        ([200, 100, 50], 20.0, 0.75, 200.0 / 255.0),
    ];
    for (rgb, h, s, v) in cases {
        let got = rgb_to_hsv(rgb);
        assert!((got.h - h).abs() < 1e-3 && (got.s - s).abs() < 1e-5 && (got.v - v).abs() < 1e-5, "{rgb:?}: {got:?}");
    }
    assert_eq!(rgb_to_hsv([0, 0, 0]), Hsv { h: 0.0, s: 0.0, v: 0.0 });
}

#[test]
fn red_segmentation_keeps_both_red_bands_only() {
    let colours: [([u8; 3], bool); 7] = [
        ([220, 20, 20], true),    // red, hue 0
        ([220, 20, 60], true),    // crimson, hue 348 (upper band)
        ([220, 50, 20], true),    // hue 9 (lower band)
        ([220, 120, 20], false),  // orange, hue 30
        ([30, 5, 5], false),      // too dark (V 0.12)
        ([230, 180, 180], false), // pink, S 0.22
        ([20, 200, 20], false),   // green
    ];
    let img = RgbImage::from_fn(colours.len() as u32, 1, |x, _| Rgb(colours[x as usize].0));
    let mask = segment_hsv(&img, &HsvSegmentation::red()).expect("ok");
    for (x, (_, keep)) in colours.iter().enumerate() {
        assert_eq!(mask.get_pixel(x as u32, 0)[0], if *keep { 255 } else { 0 }, "colour {x}");
    }
    let bad = HsvSegmentation { hue_bands: vec![HueBand { min_deg: 350.0, max_deg: 10.0 }], ..HsvSegmentation::red() };
    assert!(matches!(segment_hsv(&img, &bad), Err(VisionError::InvalidParameter { .. })));
}

#[test]
fn crops_return_offsets_and_reject_out_of_bounds() {
    let img = gradient(100, 80);
    let roi = crop(&img, Rect::band_y(20, 30, 100)).expect("ok");
    assert_eq!(roi.image.dimensions(), (100, 30));
    assert_eq!(roi.offset, (0, 20));
    assert_eq!(roi.image.get_pixel(7, 5), img.get_pixel(7, 25));
    assert_eq!(roi.to_full(7.0, 5.0), (7.0, 25.0));
    assert_eq!(
        crop(&img, Rect { x: 90, y: 0, width: 20, height: 10 }),
        Err(VisionError::RoiOutOfBounds { x: 90, y: 0, width: 20, height: 10, image_width: 100, image_height: 80 })
    );

    // Triangle: inside pixels keep their value, outside become 0.
    let white = GrayImage::from_pixel(100, 80, Luma([200]));
    let tri = [[10.0, 10.0], [60.0, 10.0], [10.0, 60.0]];
    let roi = crop_polygon(&white, &tri).expect("ok");
    assert_eq!(roi.offset, (10, 10));
    assert_eq!(roi.image.dimensions(), (51, 51));
    assert_eq!(roi.image.get_pixel(5, 5)[0], 200); // (15, 15) inside
    assert_eq!(roi.image.get_pixel(45, 45)[0], 0); // (55, 55) outside
    let inside = roi.image.iter().filter(|&&v| v > 0).count();
    assert!((inside as f64 - 1250.0).abs() < 60.0, "{inside} pixels inside a 1250 px² triangle");
    assert!(matches!(crop_polygon(&white, &tri[..2]), Err(VisionError::EmptyPolygon { vertices: 2, .. })));
    assert!(matches!(
        crop_polygon(&white, &[[200.0, 200.0], [300.0, 200.0], [250.0, 300.0]]),
        Err(VisionError::EmptyPolygon { .. })
    ));
}

#[test]
fn chain_applies_steps_in_order_and_round_trips_through_serde() {
    let chain = PreprocessChain {
        steps: vec![
            PreprocessStep::Crop(Rect { x: 10, y: 20, width: 60, height: 40 }),
            PreprocessStep::BrightnessContrast { alpha: 1.2, beta: -5.0 },
            PreprocessStep::CropPolygon { vertices: vec![[20.0, 30.0], [60.0, 30.0], [60.0, 55.0], [20.0, 55.0]] },
            PreprocessStep::Equalize,
            PreprocessStep::Clahe(ClaheConfig { tiles_x: 2, tiles_y: 2, clip_limit: 2.0 }),
            PreprocessStep::Grayscale,
        ],
    };
    let json = serde_json::to_string(&chain).expect("serialize");
    assert!(json.contains("\"step\":\"brightness_contrast\""), "{json}");
    let back: PreprocessChain = serde_json::from_str(&json).expect("deserialize");
    assert_eq!(back, chain);

    let img = RgbImage::from_fn(100, 80, |x, y| Rgb([(x * 2) as u8, (y * 3) as u8, 50]));
    let out = chain.apply(WorkImage::Rgb(img)).expect("chain");
    assert_eq!(out.offset, (20, 30));
    assert_eq!(out.image.dimensions(), (41, 26));
    assert!(matches!(out.image, WorkImage::Gray(_)));
    assert_eq!(out.to_full(0.0, 0.0), (20.0, 30.0));

    let seg =
        PreprocessChain { steps: vec![PreprocessStep::Grayscale, PreprocessStep::HsvSegment(HsvSegmentation::red())] };
    assert_eq!(
        seg.apply(WorkImage::Gray(gradient(8, 8))),
        Err(VisionError::WrongImageKind { step: "hsv_segment", expected: "rgb" })
    );
}

#[test]
fn value_channel_equalization_keeps_hue() {
    let img = RgbImage::from_fn(32, 8, |x, _| Rgb([100 + x as u8, 20, 20]));
    let out = map_value_channel(&img, equalize).expect("ok");
    // Pixels equalized to near-black lose their hue to rounding: compare the others.
    for (a, b) in img.pixels().zip(out.pixels()).filter(|(_, b)| b[0] >= 60) {
        let (ha, hb) = (rgb_to_hsv(a.0), rgb_to_hsv(b.0));
        assert!((ha.h - hb.h).abs() < 1.5 && (ha.s - hb.s).abs() < 0.05, "{a:?} -> {b:?}");
    }
    assert_eq!(out.get_pixel(31, 0)[0], 255);
}

/// `is_pointwise` says which chains may run on a whole image instead of strip by strip: for
/// those, the two halves processed apart must give the whole processed at once; the histogram
/// steps, which it must not call pointwise, do not on an image whose halves differ.
#[test]
fn pointwise_chains_give_the_same_pixels_on_parts_as_on_the_whole() {
    let (w, h) = (40u32, 30u32);
    // A dark top half and a bright, reddish bottom half.
    let image = RgbImage::from_fn(w, h, |x, y| {
        let v = ((x * 7 + y * 3) % 40) as u8;
        if y < h / 2 { Rgb([v, v / 2, v]) } else { Rgb([150 + v, 60 + v, 50]) }
    });
    let steps = [
        PreprocessStep::BrightnessContrast { alpha: 1.3, beta: -10.0 },
        PreprocessStep::Grayscale,
        PreprocessStep::HsvSegment(HsvSegmentation::red()),
        PreprocessStep::Equalize,
        PreprocessStep::Clahe(ClaheConfig::default()),
    ];
    for step in steps {
        let chain = PreprocessChain { steps: vec![step.clone()] };
        let run = |img: WorkImage| chain.apply(img).expect("apply").image.into_gray().expect("gray");
        let whole = run(WorkImage::Rgb(image.clone()));
        let half = |y0: u32| {
            let (band, _) = WorkImage::Rgb(image.clone()).crop(Rect::band_y(y0, h / 2, w)).expect("band");
            run(band)
        };
        let mut parts = GrayImage::new(w, h);
        image::imageops::replace(&mut parts, &half(0), 0, 0);
        image::imageops::replace(&mut parts, &half(h / 2), 0, i64::from(h / 2));
        assert_eq!(chain.is_pointwise(), parts == whole, "{step:?}");
    }
}
