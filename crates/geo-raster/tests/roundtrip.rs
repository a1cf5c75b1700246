//! Round trips through the writer and the reader: both tag forms, every
//! sample format, multi-band files (chunky and planar), and the bad-tag
//! errors, each naming its tag.

// Test helpers may unwrap (clippy.toml allows it only inside #[test] fns).
#![allow(clippy::unwrap_used)]

use std::io::Cursor;

use geo_raster::{
    Crs, GeoError, GeoRaster, GeoReference, GeoTransform, Interleave, SampleFormat, TagForm,
    WriteOptions,
};
use tiff::encoder::{TiffEncoder, colortype};
use tiff::tags::Tag;

fn georef() -> GeoReference {
    GeoReference {
        transform: GeoTransform::new(589_035.0, 756_165.0, 30.0, 30.0).unwrap(),
        crs: Some(Crs::Projected(32637)),
    }
}

/// A `w × h` raster of values representable in every sample format
/// (0..=100, so also in i8 and u8).
fn raster(w: u32, h: u32, sample: SampleFormat, salt: u32) -> GeoRaster {
    let data = (0..w * h)
        .map(|i| ((i * 7 + salt * 13) % 101) as f32)
        .collect();
    GeoRaster::new(w, h, data, sample, Some(georef())).unwrap()
}

fn round_trip(bands: &[GeoRaster], options: &WriteOptions, band: u16) -> GeoRaster {
    let mut bytes = Cursor::new(Vec::new());
    geo_raster::to_writer(&mut bytes, bands, options).unwrap();
    geo_raster::from_reader(Cursor::new(bytes.into_inner()), band).unwrap()
}

#[test]
fn both_tag_forms_round_trip() {
    for tag_form in [TagForm::PixelScaleTiepoint, TagForm::Transformation] {
        for crs in [
            Some(Crs::Projected(32725)),
            Some(Crs::Geographic(4326)),
            None,
        ] {
            let mut r = raster(5, 3, SampleFormat::F32, 1);
            r.georef = Some(GeoReference {
                transform: GeoTransform::new(-12.5, 51.25, 0.25, 0.125).unwrap(),
                crs,
            });
            let options = WriteOptions {
                tag_form,
                ..WriteOptions::default()
            };
            assert_eq!(
                round_trip(&[r.clone()], &options, 1),
                r,
                "{tag_form:?} {crs:?}"
            );
        }
    }
}

#[test]
fn a_plain_tiff_has_no_georeference() {
    let mut r = raster(4, 4, SampleFormat::U8, 0);
    r.georef = None;
    assert_eq!(round_trip(&[r.clone()], &WriteOptions::default(), 1), r);
}

#[test]
fn every_sample_format_round_trips() {
    for sample in SampleFormat::ALL {
        let mut r = raster(6, 4, sample, 2);
        if matches!(
            sample,
            SampleFormat::I8 | SampleFormat::I16 | SampleFormat::I32
        ) {
            r.data[0] = -100.0;
        }
        if matches!(sample, SampleFormat::F32 | SampleFormat::F64) {
            r.data[1] = 0.125;
        }
        let back = round_trip(&[r.clone()], &WriteOptions::default(), 1);
        assert_eq!(back.sample, sample);
        assert_eq!(back, r, "{sample:?}");
    }
}

#[test]
fn any_band_of_a_chunky_or_planar_file() {
    for interleave in [Interleave::Chunky, Interleave::Planar] {
        for sample in [SampleFormat::U8, SampleFormat::I16, SampleFormat::F64] {
            let bands: Vec<GeoRaster> = (0..4).map(|b| raster(7, 5, sample, b)).collect();
            let options = WriteOptions {
                interleave,
                ..WriteOptions::default()
            };
            let mut bytes = Cursor::new(Vec::new());
            geo_raster::to_writer(&mut bytes, &bands, &options).unwrap();
            let bytes = bytes.into_inner();
            let info = geo_raster::info_from_reader(Cursor::new(bytes.clone())).unwrap();
            assert_eq!(
                (info.bands, info.planar),
                (4, interleave == Interleave::Planar)
            );
            for (b, expected) in bands.iter().enumerate() {
                let band = u16::try_from(b + 1).unwrap();
                let back = geo_raster::from_reader(Cursor::new(bytes.clone()), band).unwrap();
                assert_eq!(&back, expected, "{interleave:?} {sample:?} band {band}");
            }
            for band in [0, 5] {
                assert!(matches!(
                    geo_raster::from_reader(Cursor::new(bytes.clone()), band),
                    Err(GeoError::BandOutOfRange { band: b, bands: 4 }) if b == band
                ));
            }
        }
    }
}

#[test]
fn the_writer_refuses_bad_shapes() {
    let good = raster(3, 3, SampleFormat::U8, 0);
    let mut short = good.clone();
    short.data.pop();
    let other = raster(4, 3, SampleFormat::U8, 0);
    for bands in [vec![], vec![short], vec![good, other]] {
        let result =
            geo_raster::to_writer(Cursor::new(Vec::new()), &bands, &WriteOptions::default());
        assert!(matches!(result, Err(GeoError::Shape { .. })), "{result:?}");
    }
    assert!(matches!(
        GeoRaster::new(2, 2, vec![0.0; 3], SampleFormat::U8, None),
        Err(GeoError::Shape { .. })
    ));
}

/// A 2 × 2 8-bit TIFF with these GeoTIFF tags, straight from `tiff`'s
/// encoder (the crate's own writer only writes valid tags).
fn with_tags(
    scale: Option<&[f64]>,
    tiepoint: Option<&[f64]>,
    matrix: Option<&[f64]>,
    keys: Option<&[u16]>,
) -> Vec<u8> {
    let mut bytes = Cursor::new(Vec::new());
    let mut encoder = TiffEncoder::new(&mut bytes).unwrap();
    let mut image = encoder.new_image::<colortype::Gray8>(2, 2).unwrap();
    let dir = image.encoder();
    if let Some(v) = scale {
        dir.write_tag(Tag::ModelPixelScaleTag, v).unwrap();
    }
    if let Some(v) = tiepoint {
        dir.write_tag(Tag::ModelTiepointTag, v).unwrap();
    }
    if let Some(v) = matrix {
        dir.write_tag(Tag::ModelTransformationTag, v).unwrap();
    }
    if let Some(v) = keys {
        dir.write_tag(Tag::GeoKeyDirectoryTag, v).unwrap();
    }
    image.write_data(&[1, 2, 3, 4]).unwrap();
    bytes.into_inner()
}

fn bad_tag(bytes: Vec<u8>) -> (&'static str, String) {
    match geo_raster::from_reader(Cursor::new(bytes), 1) {
        Err(GeoError::BadTag { tag, reason }) => (tag, reason),
        other => panic!("expected a bad tag, got {other:?}"),
    }
}

const TIE: &[f64] = &[0.0, 0.0, 0.0, 500_000.0, 4_000_000.0, 0.0];
const SCALE: &[f64] = &[30.0, 30.0, 0.0];
#[rustfmt::skip]
const MATRIX: [f64; 16] = [
    30.0, 0.0, 0.0, 500_000.0,
    0.0, -30.0, 0.0, 4_000_000.0,
    0.0, 0.0, 0.0, 0.0,
    0.0, 0.0, 0.0, 1.0,
];

#[test]
fn the_hand_written_tags_read_as_expected() {
    let expected = GeoTransform::new(500_000.0, 4_000_000.0, 30.0, 30.0).unwrap();
    for bytes in [
        with_tags(Some(SCALE), Some(TIE), None, None),
        with_tags(None, None, Some(&MATRIX), None),
    ] {
        let r = geo_raster::from_reader(Cursor::new(bytes), 1).unwrap();
        assert_eq!(r.georef.map(|g| g.transform), Some(expected));
        assert_eq!(r.georef.and_then(|g| g.crs), None);
    }
    // a tie point at pixel (10, 20) and PixelIsPoint: the corner origin moves
    let tie = [10.0, 20.0, 0.0, 500_300.0, 3_999_400.0, 0.0];
    let keys = [1, 1, 0, 2, 1025, 0, 1, 2, 3072, 0, 1, 32633];
    let r = geo_raster::from_reader(
        Cursor::new(with_tags(Some(SCALE), Some(&tie), None, Some(&keys))),
        1,
    )
    .unwrap();
    let g = r.georef.unwrap();
    assert_eq!(g.crs, Some(Crs::Projected(32633)));
    assert_eq!(
        g.transform,
        GeoTransform::new(500_000.0 - 15.0, 4_000_000.0 + 15.0, 30.0, 30.0).unwrap()
    );
    // user-defined CRS: no code
    let keys = [1, 1, 0, 1, 3072, 0, 1, 32767];
    let r = geo_raster::from_reader(
        Cursor::new(with_tags(Some(SCALE), Some(TIE), None, Some(&keys))),
        1,
    )
    .unwrap();
    assert_eq!(r.georef.unwrap().crs, None);
}

#[test]
fn each_bad_tag_is_an_error_naming_it() {
    let scale_cases: [&[f64]; 6] = [
        &[0.0, 30.0, 0.0],
        &[30.0, -30.0, 0.0],
        &[f64::NAN, 30.0, 0.0],
        &[30.0, f64::INFINITY, 0.0],
        &[30.0],
        &[-1.0, -1.0],
    ];
    for scale in scale_cases {
        let (tag, reason) = bad_tag(with_tags(Some(scale), Some(TIE), None, None));
        assert_eq!(tag, "ModelPixelScaleTag", "{scale:?}: {reason}");
    }
    let tie_cases: [&[f64]; 3] = [
        &[0.0, 0.0, 0.0, 1.0, 2.0],
        &[0.0, 0.0, 0.0, f64::NAN, 2.0, 0.0],
        &[0.0; 7],
    ];
    for tie in tie_cases {
        let (tag, reason) = bad_tag(with_tags(Some(SCALE), Some(tie), None, None));
        assert_eq!(tag, "ModelTiepointTag", "{tie:?}: {reason}");
    }
    // a tie point without a pixel scale, a scale without a tie point
    assert_eq!(
        bad_tag(with_tags(None, Some(TIE), None, None)).0,
        "ModelTiepointTag"
    );
    assert_eq!(
        bad_tag(with_tags(Some(SCALE), None, None, None)).0,
        "ModelPixelScaleTag"
    );
    // matrices: rotation, shear, zero / negative pixel size, NaN, wrong count
    let mut cases = Vec::new();
    for (index, value) in [
        (1, 0.5),
        (4, -0.25),
        (0, 0.0),
        (0, -30.0),
        (5, 30.0),
        (5, 0.0),
        (3, f64::NAN),
        (7, f64::INFINITY),
    ] {
        let mut m = MATRIX;
        m[index] = value;
        cases.push(m.to_vec());
    }
    cases.push(MATRIX[..12].to_vec());
    for m in cases {
        let (tag, reason) = bad_tag(with_tags(None, None, Some(&m), None));
        assert_eq!(tag, "ModelTransformationTag", "{m:?}: {reason}");
    }
    let mut rotated = MATRIX;
    rotated[1] = 1.0;
    assert!(
        bad_tag(with_tags(None, None, Some(&rotated), None))
            .1
            .contains("rotation")
    );
    // both forms at once
    assert_eq!(
        bad_tag(with_tags(Some(SCALE), Some(TIE), Some(&MATRIX), None)).0,
        "ModelTransformationTag"
    );
    // key directories: too short, wrong version, fewer entries than announced, bad raster type, a CRS key not inline
    let key_cases: [&[u16]; 5] = [
        &[1, 1, 0],
        &[2, 1, 0, 0],
        &[1, 1, 0, 2, 3072, 0, 1, 32633],
        &[1, 1, 0, 1, 1025, 0, 1, 7],
        &[1, 1, 0, 1, 3072, 34736, 1, 0],
    ];
    for keys in key_cases {
        let (tag, reason) = bad_tag(with_tags(Some(SCALE), Some(TIE), None, Some(keys)));
        assert_eq!(tag, "GeoKeyDirectoryTag", "{keys:?}: {reason}");
    }
    // the message names the tag
    let error = geo_raster::from_reader(
        Cursor::new(with_tags(Some(&[0.0, 30.0, 0.0]), Some(TIE), None, None)),
        1,
    )
    .unwrap_err();
    assert_eq!(
        error.to_string(),
        "ModelPixelScaleTag: pixel size X = 0 (must be > 0)"
    );
}

#[test]
fn not_a_tiff_and_a_missing_file_are_errors() {
    assert!(matches!(
        geo_raster::from_reader(Cursor::new(b"not a tiff at all".to_vec()), 1),
        Err(GeoError::Tiff(_))
    ));
    assert!(matches!(
        geo_raster::read("/nonexistent/x.tif", 1),
        Err(GeoError::Open { .. })
    ));
}

#[test]
fn resampling_is_exact_on_its_own_grid_and_averages_areas() {
    let r = raster(6, 4, SampleFormat::F32, 3);
    let t = r.georef.unwrap().transform;
    let same = r.resample_onto(&t, 6, 4).unwrap();
    for (a, b) in same.data.iter().zip(&r.data) {
        assert!((a - b).abs() < 1e-4, "{a} {b}");
    }
    // pixels twice the size: each the mean of 2 × 2 source pixels
    let coarse_t = GeoTransform {
        pixel_width: 60.0,
        pixel_height: 60.0,
        ..t
    };
    let coarse = r.resample_onto(&coarse_t, 3, 2).unwrap();
    for row in 0..2 {
        for col in 0..3 {
            let mean = (0..2)
                .flat_map(|dr| (0..2).map(move |dc| (2 * col + dc, 2 * row + dr)))
                .map(|(c, rr)| r.get(c, rr).unwrap())
                .sum::<f32>()
                / 4.0;
            assert!((coarse.get(col, row).unwrap() - mean).abs() < 1e-4);
        }
    }
    // shifted half a grid east: the right half has no data (NaN)
    let shifted = GeoTransform {
        origin_easting: t.origin_easting + 90.0,
        ..t
    };
    let s = r.resample_onto(&shifted, 6, 4).unwrap();
    assert!(s.get(2, 0).unwrap().is_finite());
    assert!(s.get(3, 0).unwrap().is_nan());
    assert!((s.get(0, 1).unwrap() - r.get(3, 1).unwrap()).abs() < 1e-4);
}
