use sightline_sim::{CellKind, render_cell};
#[test]
#[ignore]
fn scratch_render() {
    let t = std::time::Instant::now();
    let (frame, gt) = render_cell(CellKind::Labware, 1, 0, &[]).unwrap();
    eprintln!("render {:?}", t.elapsed());
    frame.color.save("/tmp/lw_color.png").unwrap();
    for g in &gt {
        eprintln!("{} {} {:?} {:?} {:?}", g.class, g.obj_id, g.corners_px, g.points_of_interest, g.attributes);
    }
    eprintln!("{:?}", frame.rig);
    eprintln!("{:?}", frame.base_from_camera);
    for (k, v) in [("sun", "sun"), ("nl", "N_L")] {
        let (f, _) = render_cell(CellKind::Labware, 1, 0, &[("lighting".into(), v.into())]).unwrap();
        f.color.save(format!("/tmp/lw_{k}.png")).unwrap();
    }
    let (f, _) = render_cell(CellKind::Labware, 1, 0, &[("mark_style".into(), "red_white".into())]).unwrap();
    f.color.save("/tmp/lw_red.png").unwrap();
    sightline_sim::mark_image(sightline_sim::MarkKind::Lid, 8, 4.0).save("/tmp/mark8.png").unwrap();
    sightline_sim::mark_image(sightline_sim::MarkKind::Holder, 3, 4.0).save("/tmp/holder3.png").unwrap();
}
