//! Middlebury PFM (portable float map) reading and writing, single channel.
//!
//! PFM stores rows bottom to top; a negative scale means little-endian samples.

use crate::error::{Result, StereoTsdfError};
use crate::image::Image;
use std::io::Write;

/// Encodes `img` as a little-endian grayscale PFM (`Pf`), rows bottom to top.
pub fn encode_pfm(img: &Image<f32>) -> Vec<u8> {
    let (w, h) = img.size();
    let mut out = format!("Pf\n{w} {h}\n-1.0\n").into_bytes();
    out.reserve(w * h * 4);
    for v in (0..h).rev() {
        for u in 0..w {
            out.extend_from_slice(&img.at(u, v).to_le_bytes());
        }
    }
    out
}

/// Writes `img` to `path` as PFM.
pub fn write_pfm(path: impl AsRef<std::path::Path>, img: &Image<f32>) -> Result<()> {
    let path = path.as_ref();
    let io = |e: std::io::Error| StereoTsdfError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    let mut f = std::fs::File::create(path).map_err(io)?;
    f.write_all(&encode_pfm(img)).map_err(io)
}

/// Decodes a single-channel PFM (`Pf`); colour files (`PF`) keep their first channel.
pub fn decode_pfm(bytes: &[u8]) -> Result<Image<f32>> {
    let mut fields = Vec::with_capacity(4);
    let mut pos = 0;
    while fields.len() < 4 {
        while pos < bytes.len() && bytes[pos].is_ascii_whitespace() {
            pos += 1;
        }
        let start = pos;
        while pos < bytes.len() && !bytes[pos].is_ascii_whitespace() {
            pos += 1;
        }
        if start == pos {
            return Err(StereoTsdfError::Pfm("truncated header".into()));
        }
        fields.push(String::from_utf8_lossy(&bytes[start..pos]).into_owned());
    }
    pos += 1; // the single whitespace byte after the scale
    let channels = match fields[0].as_str() {
        "Pf" => 1,
        "PF" => 3,
        other => return Err(StereoTsdfError::Pfm(format!("bad magic {other:?}"))),
    };
    let parse = |s: &str| {
        s.parse::<usize>()
            .map_err(|_| StereoTsdfError::Pfm(format!("bad size {s:?}")))
    };
    let (w, h) = (parse(&fields[1])?, parse(&fields[2])?);
    let scale: f32 = fields[3]
        .parse()
        .map_err(|_| StereoTsdfError::Pfm(format!("bad scale {:?}", fields[3])))?;
    let need = w * h * channels * 4;
    if bytes.len() < pos + need {
        return Err(StereoTsdfError::Pfm(format!(
            "{} data bytes, expected {need}",
            bytes.len().saturating_sub(pos)
        )));
    }
    let data = &bytes[pos..pos + need];
    let mut img = Image::filled(w, h, 0.0f32);
    for row in 0..h {
        for u in 0..w {
            let i = ((row * w + u) * channels) * 4;
            let b = [data[i], data[i + 1], data[i + 2], data[i + 3]];
            let x = if scale < 0.0 {
                f32::from_le_bytes(b)
            } else {
                f32::from_be_bytes(b)
            };
            img.set(u, h - 1 - row, x);
        }
    }
    Ok(img)
}

/// Reads a PFM file.
pub fn read_pfm(path: impl AsRef<std::path::Path>) -> Result<Image<f32>> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| StereoTsdfError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    decode_pfm(&bytes)
}
