//! The Princeton Segmentation Benchmark (Chen, Golovinskiy, Funkhouser
//! 2009): its id-to-category table (DESIGN.md section 2) and object ids.

/// Categories in id order: ids `20k+1 ..= 20k+20` belong to `CATEGORIES[k]`.
/// Spring (261-280) is not distributed with the benchmark.
pub const CATEGORIES: [&str; 20] = [
    "human",
    "cup",
    "glasses",
    "airplane",
    "ant",
    "chair",
    "octopus",
    "table",
    "teddy",
    "hand",
    "plier",
    "fish",
    "bird",
    "spring",
    "armadillo",
    "bust",
    "mech",
    "bearing",
    "vase",
    "fourleg",
];

/// Category of a benchmark id (1..=400).
pub fn category(id: u32) -> Option<&'static str> {
    (1..=400).contains(&id).then(|| CATEGORIES[((id - 1) / 20) as usize])
}

/// Object id `<category>-<id, four digits>`, e.g. `fourleg-0381`.
pub fn object_id(id: u32) -> Option<String> {
    category(id).map(|c| format!("{c}-{id:04}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table() {
        assert_eq!(category(1), Some("human"));
        assert_eq!(category(20), Some("human"));
        assert_eq!(category(21), Some("cup"));
        assert_eq!(category(381), Some("fourleg"));
        assert_eq!(category(400), Some("fourleg"));
        assert_eq!(category(0), None);
        assert_eq!(category(401), None);
        assert_eq!(object_id(381).unwrap(), "fourleg-0381");
        assert_eq!(object_id(9).unwrap(), "human-0009");
    }
}
