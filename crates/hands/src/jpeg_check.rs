//! Whether a baseline JPEG's scan is complete: a walk over its Huffman-coded blocks (no
//! inverse DCT) that counts the MCUs before the scan data ends. Decoders fill a scan cut short
//! with made-up blocks and say nothing; this tells a complete picture from a cut or damaged one.
//! Progressive and arithmetic-coded files are not walked (`Unknown`).

/// What the walk found.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ScanCheck {
    /// Every MCU of every scan is there.
    Complete,
    /// The data is cut or damaged; the text says how.
    Damaged(String),
    /// Not a baseline Huffman JPEG (or no scan found): not checked.
    Unknown,
}

#[derive(Clone, Default)]
struct Huffman {
    /// (code length, code, symbol) sorted by length then code.
    codes: Vec<(u8, u16, u8)>,
}

impl Huffman {
    fn new(counts: &[u8; 16], symbols: &[u8]) -> Huffman {
        let mut codes = Vec::with_capacity(symbols.len());
        let (mut code, mut k) = (0u16, 0usize);
        for (len, &n) in counts.iter().enumerate() {
            for _ in 0..n {
                if let Some(&s) = symbols.get(k) {
                    codes.push((len as u8 + 1, code, s));
                }
                code = code.wrapping_add(1);
                k += 1;
            }
            code = code.wrapping_shl(1);
        }
        Huffman { codes }
    }
}

struct Bits<'a> {
    data: &'a [u8],
    pos: usize,
    acc: u32,
    n: u32,
    /// A marker (other than a restart marker handled by the caller) ended the data.
    marker: Option<u8>,
}

impl Bits<'_> {
    fn bit(&mut self) -> Option<u32> {
        if self.n == 0 {
            if self.marker.is_some() {
                return None;
            }
            let b = *self.data.get(self.pos)?;
            if b == 0xFF {
                match self.data.get(self.pos + 1) {
                    Some(0x00) => self.pos += 2,
                    Some(&m) => {
                        self.marker = Some(m);
                        return None;
                    }
                    None => return None,
                }
            } else {
                self.pos += 1;
            }
            self.acc = b as u32;
            self.n = 8;
        }
        self.n -= 1;
        Some((self.acc >> self.n) & 1)
    }

    fn skip(&mut self, k: u32) -> Option<()> {
        for _ in 0..k {
            self.bit()?;
        }
        Some(())
    }

    fn symbol(&mut self, h: &Huffman) -> Result<u8, String> {
        let (mut code, mut len) = (0u16, 0u8);
        let mut i = 0;
        while len < 16 {
            code = (code << 1) | self.bit().ok_or_else(|| "end".to_string())? as u16;
            len += 1;
            while i < h.codes.len() && h.codes[i].0 < len {
                i += 1;
            }
            let mut j = i;
            while j < h.codes.len() && h.codes[j].0 == len {
                if h.codes[j].1 == code {
                    return Ok(h.codes[j].2);
                }
                j += 1;
            }
        }
        Err("an invalid Huffman code".into())
    }

    /// Skips to the byte after a restart marker; true if one was there.
    fn restart(&mut self) -> bool {
        self.n = 0;
        match self.marker {
            Some(m) if (0xD0..=0xD7).contains(&m) => {
                self.pos += 2;
                self.marker = None;
                true
            }
            None => {
                if self.data.get(self.pos) == Some(&0xFF)
                    && self.data.get(self.pos + 1).is_some_and(|m| (0xD0..=0xD7).contains(m))
                {
                    self.pos += 2;
                    return true;
                }
                false
            }
            _ => false,
        }
    }
}

#[derive(Clone, Copy)]
struct Component {
    id: u8,
    h: u8,
    v: u8,
}

/// Walks the scans of `bytes` (a JPEG) and says whether they are complete.
pub fn check(bytes: &[u8]) -> ScanCheck {
    let mut dc: [Huffman; 4] = Default::default();
    let mut ac: [Huffman; 4] = Default::default();
    let mut frame: Option<(u16, u16, Vec<Component>)> = None;
    let mut restart_interval = 0u16;
    let mut pos = 2;
    let mut scans = 0;
    let be16 = |p: usize| -> Option<u16> { Some(u16::from_be_bytes([*bytes.get(p)?, *bytes.get(p + 1)?])) };
    loop {
        // Find the next marker.
        while pos < bytes.len() && bytes[pos] != 0xFF {
            pos += 1;
        }
        while pos < bytes.len() && bytes[pos] == 0xFF {
            pos += 1;
        }
        let Some(&m) = bytes.get(pos) else {
            return if scans > 0 {
                ScanCheck::Damaged("no end-of-image marker".into())
            } else {
                ScanCheck::Unknown
            };
        };
        pos += 1;
        match m {
            0xD9 => return if scans > 0 { ScanCheck::Complete } else { ScanCheck::Unknown },
            0xD0..=0xD7 | 0x01 => continue,
            _ => {}
        }
        let Some(len) = be16(pos) else { return ScanCheck::Damaged("a segment is cut short".into()) };
        let seg = pos + 2..pos + len as usize;
        if seg.end > bytes.len() || len < 2 {
            return ScanCheck::Damaged(format!("segment 0xFF{m:02X} runs past the end of the file"));
        }
        let s = &bytes[seg.clone()];
        match m {
            0xC0 | 0xC1 => {
                if s.len() < 6 {
                    return ScanCheck::Damaged("bad frame header".into());
                }
                let (h, w, n) =
                    (u16::from_be_bytes([s[1], s[2]]), u16::from_be_bytes([s[3], s[4]]), s[5] as usize);
                if s.len() < 6 + 3 * n || n == 0 {
                    return ScanCheck::Damaged("bad frame header".into());
                }
                let comps = (0..n)
                    .map(|i| Component {
                        id: s[6 + 3 * i],
                        h: (s[7 + 3 * i] >> 4).max(1),
                        v: (s[7 + 3 * i] & 15).max(1),
                    })
                    .collect();
                frame = Some((w, h, comps));
            }
            0xC2 | 0xC3 | 0xC5..=0xC7 | 0xC9..=0xCB | 0xCD..=0xCF => return ScanCheck::Unknown,
            0xC4 => {
                let mut p = 0;
                while p + 17 <= s.len() {
                    let (class, id) = (s[p] >> 4, (s[p] & 15) as usize);
                    let mut counts = [0u8; 16];
                    counts.copy_from_slice(&s[p + 1..p + 17]);
                    let total: usize = counts.iter().map(|&c| c as usize).sum();
                    if p + 17 + total > s.len() || id > 3 {
                        return ScanCheck::Damaged("bad Huffman table".into());
                    }
                    let t = Huffman::new(&counts, &s[p + 17..p + 17 + total]);
                    if class == 0 {
                        dc[id] = t;
                    } else {
                        ac[id] = t;
                    }
                    p += 17 + total;
                }
            }
            0xDD if s.len() >= 2 => restart_interval = u16::from_be_bytes([s[0], s[1]]),
            0xDA => {
                let Some((w, h, comps)) = &frame else {
                    return ScanCheck::Damaged("a scan before the frame header".into());
                };
                let n = *s.first().unwrap_or(&0) as usize;
                if n == 0 || s.len() < 1 + 2 * n {
                    return ScanCheck::Damaged("bad scan header".into());
                }
                let mut scan: Vec<(Component, usize, usize)> = Vec::new();
                for i in 0..n {
                    let (cid, t) = (s[1 + 2 * i], s[2 + 2 * i]);
                    let Some(c) = comps.iter().find(|c| c.id == cid) else {
                        return ScanCheck::Damaged("a scan names an unknown component".into());
                    };
                    scan.push((*c, (t >> 4) as usize & 3, (t & 15) as usize & 3));
                }
                let hmax = comps.iter().map(|c| c.h).max().unwrap_or(1) as usize;
                let vmax = comps.iter().map(|c| c.v).max().unwrap_or(1) as usize;
                let (w, h) = (*w as usize, *h as usize);
                // Interleaved: MCUs of hmax×vmax blocks; one component: its own blocks.
                let (mcus, blocks): (usize, Vec<(usize, usize, usize)>) = if n == 1 {
                    let (c, d, a) = scan[0];
                    let cw = (w * c.h as usize).div_ceil(hmax);
                    let ch = (h * c.v as usize).div_ceil(vmax);
                    (cw.div_ceil(8) * ch.div_ceil(8), vec![(1, d, a)])
                } else {
                    let m = w.div_ceil(8 * hmax) * h.div_ceil(8 * vmax);
                    (m, scan.iter().map(|(c, d, a)| (c.h as usize * c.v as usize, *d, *a)).collect())
                };
                let mut bits = Bits { data: bytes, pos: seg.end, acc: 0, n: 0, marker: None };
                let mut done = 0usize;
                while done < mcus {
                    if restart_interval > 0
                        && done > 0
                        && done.is_multiple_of(restart_interval as usize)
                        && !bits.restart()
                    {
                        return ScanCheck::Damaged(format!(
                            "a restart marker is missing after {done} of {mcus} MCUs"
                        ));
                    }
                    for &(count, d, a) in &blocks {
                        for _ in 0..count {
                            let walk = (|| -> Result<(), String> {
                                let s = bits.symbol(&dc[d])?;
                                bits.skip(s as u32).ok_or("end")?;
                                let mut k = 1;
                                while k < 64 {
                                    let rs = bits.symbol(&ac[a])?;
                                    let (r, sz) = (rs >> 4, rs & 15);
                                    if sz == 0 {
                                        if r == 15 {
                                            k += 16;
                                            continue;
                                        }
                                        break;
                                    }
                                    k += r as usize;
                                    bits.skip(sz as u32).ok_or("end")?;
                                    k += 1;
                                }
                                if k > 64 {
                                    return Err("coefficients past the end of a block".into());
                                }
                                Ok(())
                            })();
                            if let Err(e) = walk {
                                return ScanCheck::Damaged(if e == "end" {
                                    format!("the scan data ends after {done} of {mcus} MCUs")
                                } else {
                                    format!("{e} after {done} of {mcus} MCUs")
                                });
                            }
                        }
                    }
                    done += 1;
                }
                scans += 1;
                // Continue after the scan data: the next marker that is not a restart.
                pos = bits.pos;
                continue;
            }
            _ => {}
        }
        pos = seg.end;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn real() -> Vec<u8> {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/sparrow/peace/0.jpg");
        std::fs::read(p).unwrap()
    }

    #[test]
    fn complete_cut_and_overwritten_files() {
        let good = real();
        assert_eq!(check(&good), ScanCheck::Complete);
        let mut cut = good[..good.len() / 2].to_vec();
        cut.extend_from_slice(&[0xFF, 0xD9]);
        assert!(matches!(check(&cut), ScanCheck::Damaged(m) if m.contains("MCUs")), "{:?}", check(&cut));
        assert!(matches!(check(&good[..good.len() * 2 / 3]), ScanCheck::Damaged(_)));
    }
}
