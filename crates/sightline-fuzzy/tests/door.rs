//! The door rule file on hand-made typical feature vectors (position, height m, shape
//! regularity, size m; the numbers the crate documentation derives from door hardware norms):
//! each part's own class must win and be the only label at `S_low`.

use sightline_fuzzy::door_rules;

/// Evaluates the door rules and returns (scores by class, labels).
fn label(features: [f64; 4]) -> (Vec<(String, f64)>, Vec<String>) {
    let engine = door_rules().expect("door.toml compiles");
    assert_eq!(engine.inputs().collect::<Vec<_>>(), ["position", "height", "shape", "size"]);
    let mut scratch = engine.scratch();
    let scores = engine.evaluate(&features, &mut scratch).expect("evaluates");
    let by_class = engine.outputs().map(str::to_owned).zip(scores.iter().copied()).collect();
    let labels = engine.labels(scores).map(|l| l.class.to_owned()).collect();
    (by_class, labels)
}

fn assert_wins(features: [f64; 4], class: &str) {
    let (scores, labels) = label(features);
    let (best, best_score) = scores.iter().max_by(|a, b| a.1.total_cmp(&b.1)).expect("four outputs").clone();
    assert_eq!(best, class, "{features:?}: scores {scores:?}");
    for (other, score) in &scores {
        if other != class {
            assert!(best_score - score > 0.3, "{features:?}: {class} {best_score} vs {other} {score}");
        }
    }
    assert_eq!(labels, [class], "{features:?}: scores {scores:?}");
}

#[test]
fn lever_handle() {
    // 0.11 m in from the latch edge of a 0.86 m leaf, 1.05 m high, lever on rosette (fills
    // about 45 % of its rectangle), 155 mm across.
    assert_wins([0.11 / 0.43, 1.05, 0.45, 0.155], "handle");
}

#[test]
fn lock_cover() {
    // At the 60 mm backset, 72 mm below that handle, 40 x 80 mm with a keyhole (ratio 0.95).
    assert_wins([0.06 / 0.43, 1.05 - 0.072 - 0.02, 0.95, 0.089], "lock");
}

#[test]
fn door_plate() {
    // Centred, 1.55 m high, 150 x 50 mm.
    assert_wins([0.95, 1.55, 0.97, 0.158], "plate");
}

#[test]
fn light_switch() {
    // On the wall beside the frame (outside the leaf: clipped to 0), 1.05 m, 80 x 80 mm.
    assert_wins([-0.2, 1.05, 0.97, 0.113], "switch");
}

#[test]
fn a_sticker_in_the_middle_is_unknown() {
    // A small round sticker at the leaf's centre, chest height: no class reaches S_low.
    let (scores, labels) = label([1.0, 1.2, 0.98, 0.05]);
    assert!(labels.is_empty(), "scores {scores:?}");
}
