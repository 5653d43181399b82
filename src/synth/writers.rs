//! Writers of the lab formats, used by fixture synthesis. They write exactly what the
//! readers in `ingest` accept (the X3P writer: ISO 5436-2 with int16 heights, a z
//! increment, optional valid.bin, MD5 checksums).

use std::io::Write;
use std::path::Path;

use md5::{Digest, Md5};

/// Write a file atomically (temporary name, then rename), creating parent folders.
pub fn write_file(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d)?;
    }
    let tmp = path.with_extension("tmp-synth");
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path)
}

fn hex(d: &[u8]) -> String {
    d.iter().map(|b| format!("{b:02x}")).collect()
}

/// An X3P archive of an nx × ny map (heights in m, NaN = invalid) with int16 heights.
pub fn x3p_bytes(nx: usize, ny: usize, dx: f64, dy: f64, z: &[f64], date: &str) -> Vec<u8> {
    let zmax = z
        .iter()
        .filter(|v| v.is_finite())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let inc = (zmax / 30_000.0).max(1e-12);
    let mut data = Vec::with_capacity(2 * z.len());
    let mut valid = vec![0u8; z.len().div_ceil(8)];
    let mut any_invalid = false;
    for (i, v) in z.iter().enumerate() {
        let raw: i16 = if v.is_finite() {
            valid[i / 8] |= 1 << (i % 8);
            (v / inc).round() as i16
        } else {
            any_invalid = true;
            0
        };
        data.extend_from_slice(&raw.to_le_bytes());
    }
    let valid_xml = if any_invalid {
        format!(
            "\n      <ValidPointsLink>bindata/valid.bin</ValidPointsLink>\n      <MD5ChecksumValidPoints>{}</MD5ChecksumValidPoints>",
            hex(&Md5::digest(&valid))
        )
    } else {
        String::new()
    };
    let xml = format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<p:ISO5436_2 xmlns:p="http://www.opengps.eu/2008/ISO5436_2">
  <Record1>
    <Revision>ISO5436 - 2000</Revision>
    <FeatureType>SUR</FeatureType>
    <Axes>
      <CX><AxisType>I</AxisType><DataType>D</DataType><Increment>{dx:e}</Increment><Offset>0</Offset></CX>
      <CY><AxisType>I</AxisType><DataType>D</DataType><Increment>{dy:e}</Increment><Offset>0</Offset></CY>
      <CZ><AxisType>A</AxisType><DataType>I</DataType><Increment>{inc:e}</Increment><Offset>0</Offset></CZ>
    </Axes>
  </Record1>
  <Record2>
    <Date>{date}</Date>
    <Instrument><Manufacturer>webtraction</Manufacturer><Model>synth</Model><Serial>0</Serial><Version>{ver}</Version></Instrument>
    <CalibrationDate>{date}</CalibrationDate>
    <ProbingSystem><Type>NonContacting</Type><Identification>synthetic</Identification></ProbingSystem>
    <Comment>Synthesised by webtraction synth</Comment>
  </Record2>
  <Record3>
    <MatrixDimension><SizeX>{nx}</SizeX><SizeY>{ny}</SizeY><SizeZ>1</SizeZ></MatrixDimension>
    <DataLink>
      <PointDataLink>bindata/data.bin</PointDataLink>
      <MD5ChecksumPointData>{md5}</MD5ChecksumPointData>{valid_xml}
    </DataLink>
  </Record3>
  <Record4><ChecksumFile>md5checksum.hex</ChecksumFile></Record4>
</p:ISO5436_2>
"#,
        md5 = hex(&Md5::digest(&data)),
        ver = env!("CARGO_PKG_VERSION"),
    );
    let mut buf = std::io::Cursor::new(Vec::new());
    {
        let mut zw = zip::ZipWriter::new(&mut buf);
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .last_modified_time(zip::DateTime::default());
        let mut put = |name: &str, bytes: &[u8]| {
            zw.start_file(name, opts).expect("in-memory zip");
            zw.write_all(bytes).expect("in-memory zip");
        };
        put("main.xml", xml.as_bytes());
        put(
            "md5checksum.hex",
            format!("{} *main.xml\n", hex(&Md5::digest(xml.as_bytes()))).as_bytes(),
        );
        put("bindata/data.bin", &data);
        if any_invalid {
            put("bindata/valid.bin", &valid);
        }
        zw.finish().expect("in-memory zip");
    }
    buf.into_inner()
}

/// The ASCII height-map export (heights written in nm).
pub fn ascii_heightmap(
    surface: &str,
    location: &str,
    sample: &str,
    nx: usize,
    dx: f64,
    dy: f64,
    z: &[f64],
) -> String {
    let mut s = format!(
        "# format = heightmap-ascii/1\n# surface_id = {surface}\n# location = {location}\n# sample = {sample}\n# pixel_size_x_um = {}\n# pixel_size_y_um = {}\n# z_unit = nm\n# instrument = webtraction synth\n",
        dx * 1e6,
        dy * 1e6
    );
    for row in z.chunks(nx) {
        let cells: Vec<String> = row
            .iter()
            .map(|v| {
                if v.is_finite() {
                    format!("{:.2}", v * 1e9)
                } else {
                    "NaN".into()
                }
            })
            .collect();
        s.push_str(&cells.join(" "));
        s.push('\n');
    }
    s
}
