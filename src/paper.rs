//! The published numbers of Rice, Cole & Müftü (1999), as data: Table 1 (webs), Table 2
//! (traction), Table 3 (roughness), Table 4 (fitted contact parameters), Table 5
//! (engagement heights) and the stack-compression β. Used to synthesise the default
//! dataset and, in tests, as the reference the pipeline must reproduce.

/// Roller of the tests: radius 50.8 mm, 1.5 m long, 90° wrap.
pub const ROLLER_RADIUS_M: f64 = 0.0508;
pub const ROLLER_LENGTH_M: f64 = 1.5;
pub const WRAP_ANGLE_DEG: f64 = 90.0;
/// Dynamic tester: exit tension held at 175 N/m on a 0.75 m wide web.
pub const EXIT_TENSION_N_PER_M: f64 = 175.0;
pub const WEB_WIDTH_M: f64 = 0.75;
/// ASTM G143 strips: 25 mm wide, 87.5 N/m on the low side, 5 mm/s.
pub const STRIP_WIDTH_M: f64 = 0.025;
pub const STRIP_LOW_SIDE_N_PER_M: f64 = 87.5;
pub const STRIP_SLIP_SPEED_M_PER_S: f64 = 0.005;

/// Table 1: (description, thickness µm, density kg/m³, Young's modulus Pa).
pub const WEBS: [(&str, f64, f64, f64); 8] = [
    ("Polyethylene coated paper", 272.0, 1108.0, 4.14e9),
    ("coated Polyethylene Terephthalate", 182.0, 1358.0, 4.83e9),
    ("coated Polyethylene Terephthalate", 179.0, 1358.0, 4.83e9),
    ("uncoated Polyethylene Terephthalate", 98.0, 1358.0, 4.83e9),
    ("coated Polyethylene Terephthalate", 183.0, 1358.0, 4.83e9),
    ("coated Cellulose Triacetate", 122.0, 1358.0, 4.14e9),
    ("coated Polyethylene Terephthalate", 176.0, 1358.0, 4.83e9),
    ("coated Polyethylene Terephthalate", 118.0, 1358.0, 4.83e9),
];

/// Table 2, first row: low-speed (0.005 m/s, ASTM G143) kinetic friction per web.
pub const MU_LOW_SPEED: [f64; 8] = [0.21, 0.16, 0.18, 0.21, 0.18, 0.19, 0.19, 0.20];

/// Table 2, dynamic tester: (speed m/s, [μd per web, None where not tested]).
pub const TRACTION: [(f64, [Option<f64>; 8]); 12] = [
    (
        0.13,
        [
            None,
            Some(0.20),
            Some(0.20),
            Some(0.20),
            None,
            None,
            None,
            Some(0.15),
        ],
    ),
    (
        0.15,
        [
            None,
            None,
            Some(0.18),
            Some(0.18),
            None,
            None,
            None,
            Some(0.11),
        ],
    ),
    (
        0.23,
        [None, None, Some(0.16), Some(0.16), None, None, None, None],
    ),
    (
        0.25,
        [Some(0.33), Some(0.18), None, None, None, None, None, None],
    ),
    (
        0.28,
        [
            None,
            None,
            None,
            None,
            Some(0.13),
            Some(0.13),
            Some(0.13),
            Some(0.05),
        ],
    ),
    (
        0.51,
        [
            Some(0.30),
            Some(0.15),
            Some(0.08),
            Some(0.08),
            Some(0.07),
            Some(0.07),
            Some(0.07),
            Some(0.00),
        ],
    ),
    (
        1.02,
        [
            None,
            Some(0.10),
            Some(0.01),
            Some(0.01),
            Some(0.01),
            Some(0.01),
            Some(0.01),
            None,
        ],
    ),
    (1.52, [None, Some(0.07), None, None, None, None, None, None]),
    (2.03, [None, Some(0.04), None, None, None, None, None, None]),
    (
        2.54,
        [Some(0.09), Some(0.03), None, None, None, None, None, None],
    ),
    (5.08, [Some(0.04), None, None, None, None, None, None, None]),
    (7.62, [Some(0.01), None, None, None, None, None, None, None]),
];

/// Table 3: (Rpm mean, Rpm std, Rz mean, Rz std) in µm, webs 1–8 then the roller.
/// Four locations per web, two on the roller.
pub const ROUGHNESS: [(f64, f64, f64, f64); 9] = [
    (6.08, 0.62, 10.88, 0.60),
    (4.99, 0.62, 5.74, 0.66),
    (1.04, 0.14, 1.22, 0.20),
    (0.61, 0.30, 0.72, 0.32),
    (2.07, 0.18, 2.98, 0.10),
    (0.80, 0.08, 0.99, 0.14),
    (1.03, 0.18, 1.24, 0.23),
    (0.68, 0.06, 1.20, 0.10),
    (1.44, 0.12, 7.67, 2.09),
];

/// Stack-compression β (Pa) for webs 1, 5 and 8.
pub const STACK_BETA: [(usize, f64); 3] = [(1, 20_850.0), (5, 12_500.0), (8, 88_800.0)];

/// A closed range (low, high).
pub type Range = (f64, f64);

/// Table 4: (α_m µm, β_m Pa, α range µm, β range Pa, μ0 range).
pub const TABLE4: [(f64, f64, Range, Range, Range); 8] = [
    (
        9.5,
        20_000.0,
        (8.0, 10.0),
        (5_000.0, 40_000.0),
        (0.30, 0.45),
    ),
    (7.5, 27_500.0, (7.0, 9.0), (5_000.0, 45_000.0), (0.15, 0.30)),
    (4.0, 40_000.0, (4.0, 4.5), (5_000.0, 45_000.0), (0.15, 0.30)),
    (3.7, 37_500.0, (4.0, 4.5), (5_000.0, 45_000.0), (0.15, 0.30)),
    (4.0, 22_500.0, (4.0, 4.0), (5_000.0, 45_000.0), (0.15, 0.30)),
    (4.0, 17_500.0, (4.0, 4.0), (5_000.0, 45_000.0), (0.15, 0.30)),
    (4.0, 17_500.0, (4.0, 4.0), (5_000.0, 45_000.0), (0.15, 0.30)),
    (
        2.0,
        40_000.0,
        (2.0, 2.5),
        (10_000.0, 40_000.0),
        (0.15, 0.30),
    ),
];

/// Table 5: (α_c sum, α_c rms, α_w mean) in µm per web; the roller's α_r is 2.61 µm.
pub const TABLE5: [(f64, f64, f64); 8] = [
    (11.4, 9.1, 8.8),
    (8.3, 6.2, 5.6),
    (3.8, 2.9, 1.2),
    (3.3, 2.7, 0.7),
    (5.3, 3.8, 2.7),
    (3.6, 2.8, 1.0),
    (3.8, 2.9, 1.2),
    (3.6, 2.8, 1.0),
];
pub const ROLLER_ALPHA_UM: f64 = 2.61;

/// Web ids used in the default dataset.
pub fn web_id(k: usize) -> String {
    format!("web{}", k + 1)
}
pub const ROLLER_ID: &str = "roller1";
