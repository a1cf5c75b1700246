//! The real Landsat tiles under `fixtures/landsat`: sizes, sample formats,
//! value ranges (the fixtures README table), CRS and grid.

// Test helpers may unwrap (clippy.toml allows it only inside #[test] fns).
#![allow(clippy::unwrap_used)]

use std::path::PathBuf;

use geo_raster::{Crs, SampleFormat};

fn fixture(relative: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/landsat")
        .join(relative)
}

struct Expected {
    file: &'static str,
    size: (u32, u32),
    sample: SampleFormat,
    range: (f32, f32),
    epsg: u16,
    origin: (f64, f64),
}

const L5: (f64, f64) = (589_035.0, 756_165.0);
const L78: (f64, f64) = (483_285.0, 5_628_525.0);

const TILES: [Expected; 8] = [
    Expected {
        file: "l7-2001-l8-2013/LE07_L1TP_195025_20010730_20170204_01_T1_B3.TIF",
        size: (41, 41),
        sample: SampleFormat::I16,
        range: (32.0, 119.0),
        epsg: 32632,
        origin: L78,
    },
    Expected {
        file: "l7-2001-l8-2013/LE07_L1TP_195025_20010730_20170204_01_T1_B4.TIF",
        size: (41, 41),
        sample: SampleFormat::I16,
        range: (30.0, 99.0),
        epsg: 32632,
        origin: L78,
    },
    Expected {
        file: "l7-2001-l8-2013/LC08_L1TP_195025_20130707_20170503_01_T1_B4.TIF",
        size: (41, 41),
        sample: SampleFormat::I16,
        range: (6600.0, 15257.0),
        epsg: 32632,
        origin: L78,
    },
    Expected {
        file: "l7-2001-l8-2013/LC08_L1TP_195025_20130707_20170503_01_T1_B5.TIF",
        size: (41, 41),
        sample: SampleFormat::I16,
        range: (8337.0, 25759.0),
        epsg: 32632,
        origin: L78,
    },
    Expected {
        file: "l5-2000-2010/LT05_L1TP_167055_20000309_20161214_01_T1_B3.TIF",
        size: (101, 101),
        sample: SampleFormat::U8,
        range: (29.0, 73.0),
        epsg: 32637,
        origin: L5,
    },
    Expected {
        file: "l5-2000-2010/LT05_L1TP_167055_20000309_20161214_01_T1_B4.TIF",
        size: (101, 101),
        sample: SampleFormat::U8,
        range: (29.0, 90.0),
        epsg: 32637,
        origin: L5,
    },
    Expected {
        file: "l5-2000-2010/LT51670552010352MLK00_B3.tif",
        size: (101, 101),
        sample: SampleFormat::U8,
        range: (24.0, 60.0),
        epsg: 32637,
        origin: L5,
    },
    Expected {
        file: "l5-2000-2010/LT51670552010352MLK00_B4.tif",
        size: (101, 101),
        sample: SampleFormat::U8,
        range: (23.0, 86.0),
        epsg: 32637,
        origin: L5,
    },
];

#[test]
fn the_single_band_tiles_read_with_their_grid_and_crs() {
    for t in &TILES {
        let r = geo_raster::read(fixture(t.file), 1).unwrap();
        assert_eq!((r.width, r.height), t.size, "{}", t.file);
        assert_eq!(r.sample, t.sample, "{}", t.file);
        assert_eq!(r.min_max(), Some(t.range), "{}", t.file);
        let g = r.georef.unwrap();
        assert_eq!(g.crs, Some(Crs::Projected(t.epsg)), "{}", t.file);
        let tr = g.transform;
        assert_eq!(
            (tr.origin_easting, tr.origin_northing),
            t.origin,
            "{}",
            t.file
        );
        assert_eq!(
            (tr.pixel_width, tr.pixel_height),
            (30.0, 30.0),
            "{}",
            t.file
        );
        assert!(matches!(
            geo_raster::read(fixture(t.file), 2),
            Err(geo_raster::GeoError::BandOutOfRange { band: 2, bands: 1 })
        ));
    }
}

#[test]
fn olinda_has_six_interleaved_bands_in_utm_25s() {
    let path = fixture("olinda-l7-etm/L7_ETMs.tif");
    let info = geo_raster::read_info(&path).unwrap();
    assert_eq!(
        (info.width, info.height, info.bands, info.planar),
        (349, 352, 6, false)
    );
    assert_eq!(info.sample, SampleFormat::U8);
    let g = info.georef.unwrap();
    assert_eq!(g.epsg(), Some(31985)); // SIRGAS 2000 / UTM zone 25S
    assert!((g.transform.pixel_width - 28.5).abs() < 1e-6);
    assert!(g.transform.has_square_pixels());
    // band 4 (sample 4 of 6, NIR) is the crop fixtures/crops was cut from:
    // columns 232.., rows 208..
    let nir = geo_raster::read(&path, 4).unwrap();
    let crop = image::open(fixture("../crops/olinda-l7-b4-x232-y208-64x64.png"))
        .unwrap()
        .to_luma8();
    for (c, r, v) in crop.enumerate_pixels() {
        assert_eq!(
            nir.get(232 + c, 208 + r),
            Some(f32::from(v[0])),
            "pixel ({c}, {r}) of the crop"
        );
    }
    // the same band through a planar re-encoding of all six
    let bands: Vec<geo_raster::GeoRaster> = (1..=6)
        .map(|b| geo_raster::read(&path, b).unwrap())
        .collect();
    let mut bytes = std::io::Cursor::new(Vec::new());
    let options = geo_raster::WriteOptions {
        interleave: geo_raster::Interleave::Planar,
        ..Default::default()
    };
    geo_raster::to_writer(&mut bytes, &bands, &options).unwrap();
    assert_eq!(
        geo_raster::from_reader(std::io::Cursor::new(bytes.into_inner()), 4).unwrap(),
        nir
    );
    let ranges: Vec<(f32, f32)> = (1..=6)
        .map(|b| geo_raster::read(&path, b).unwrap().min_max().unwrap())
        .collect();
    assert_eq!(
        ranges,
        [
            (47.0, 255.0),
            (32.0, 255.0),
            (21.0, 255.0),
            (9.0, 255.0),
            (1.0, 255.0),
            (1.0, 255.0)
        ]
    );
}
