//! Print what a GeoTIFF holds: `cargo run -p geo-raster --example info -- FILE...`.

fn main() -> Result<(), Box<dyn std::error::Error>> {
    for path in std::env::args().skip(1) {
        let info = geo_raster::read_info(&path)?;
        println!("{path}: {info:?}");
        for band in 1..=info.bands {
            let raster = geo_raster::read(&path, band)?;
            println!("  band {band}: min/max {:?}", raster.min_max());
        }
    }
    Ok(())
}
