//! Fixed furniture shared by the simulator and the planner, so that both
//! see the same obstacles: the dishwasher rack of Sec. 6.3.

use nalgebra::Vector3;

/// An axis-aligned box of a fixture, base frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FixtureBox {
    pub name: String,
    pub centre: Vector3<f64>,
    pub half_extents: Vector3<f64>,
}

/// Half-size of the rack's floor (x, y), metres.
pub const RACK_HALF_SIZE: [f64; 2] = [0.17, 0.24];
/// The rack's floor stands this far above the table top, metres.
pub const RACK_FLOOR_HEIGHT: f64 = 0.03;
/// Where items stand, as y offsets from the rack's centre: the middle slot
/// and one either side, between the two rows of tines.
pub const RACK_SLOTS_Y: [f64; 3] = [0.0, -0.16, 0.16];
/// Height of the rack's walls above its floor, metres.
pub const RACK_WALL_HEIGHT: f64 = 0.08;
/// Height of a tine above the rack's floor, metres.
pub const RACK_TINE_HEIGHT: f64 = 0.08;
/// Half the thickness of the rack's wire (walls, floor, tines), metres.
pub const RACK_WIRE_HALF: f64 = 0.003;
/// The two rows of tines, as y offsets from the rack's centre, between the
/// middle slot and each outer one.
pub const RACK_TINE_ROWS_Y: [f64; 2] = [-0.08, 0.08];

/// The top of the rack's floor, where items stand, for a table top at
/// `table_top`.
pub fn rack_floor(table_top: f64) -> f64 {
    table_top + RACK_FLOOR_HEIGHT
}

/// A dishwasher-like rack of thin wire bars centred at `centre_xy` on a
/// table whose top is at `table_top`: floor, four walls 8 cm high, and two
/// rows of five 8 cm tines between the slots ([`RACK_SLOTS_Y`]), each row
/// joined at the top by a rail.
pub fn dishwasher_rack(centre_xy: [f64; 2], table_top: f64) -> Vec<FixtureBox> {
    let [x0, y0] = centre_xy;
    let [hx, hy] = RACK_HALF_SIZE;
    let (wall_h, wire, tine_h) = (RACK_WALL_HEIGHT, RACK_WIRE_HALF, RACK_TINE_HEIGHT);
    let floor = rack_floor(table_top);
    let mut boxes = Vec::new();
    let mut add = |name: String, c: Vector3<f64>, he: Vector3<f64>| {
        boxes.push(FixtureBox {
            name,
            centre: c,
            half_extents: he,
        })
    };
    add(
        "rack floor".into(),
        Vector3::new(x0, y0, floor - wire),
        Vector3::new(hx, hy, wire),
    );
    for (k, s) in [-1.0, 1.0].into_iter().enumerate() {
        add(
            format!("rack wall x{k}"),
            Vector3::new(x0 + s * hx, y0, floor + wall_h / 2.0),
            Vector3::new(wire, hy, wall_h / 2.0),
        );
        add(
            format!("rack wall y{k}"),
            Vector3::new(x0, y0 + s * hy, floor + wall_h / 2.0),
            Vector3::new(hx, wire, wall_h / 2.0),
        );
    }
    for (row, dy) in RACK_TINE_ROWS_Y.into_iter().enumerate() {
        // The wire joining the row's tops, as a real rack's: a plate
        // leaning on it rests there (on a bare tine's top it slid over).
        add(
            format!("rack rail {row}"),
            Vector3::new(x0, y0 + dy, floor + tine_h - wire),
            Vector3::new(hx, wire, wire),
        );
        for k in 0..5 {
            let tx = x0 - hx + (k as f64 + 0.5) * (2.0 * hx / 5.0);
            add(
                format!("rack tine {row}.{k}"),
                Vector3::new(tx, y0 + dy, floor + tine_h / 2.0),
                Vector3::new(wire, wire, tine_h / 2.0),
            );
        }
    }
    boxes
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rack_stands_on_the_table_with_its_slots_clear_of_the_tines() {
        let boxes = dishwasher_rack([0.3, 0.1], 0.02);
        assert_eq!(boxes.len(), 1 + 4 + 2 + 10);
        let lowest = boxes
            .iter()
            .map(|b| b.centre.z - b.half_extents.z)
            .fold(f64::INFINITY, f64::min);
        assert!((lowest - (0.02 + RACK_FLOOR_HEIGHT - 0.006)).abs() < 1e-12);
        for dy in RACK_SLOTS_Y {
            let y = 0.1 + dy;
            for b in boxes
                .iter()
                .filter(|b| b.name.contains("tine") || b.name.contains("rail"))
            {
                assert!((b.centre.y - y).abs() > 0.05, "{} at slot {dy}", b.name);
            }
        }
    }
}
