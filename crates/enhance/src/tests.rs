//! The conditioning on real photos: land photos are left alone under `auto`, a veiled and
//! colour-cast copy of a photo is judged underwater and brought back towards the photo.

use super::*;
use diversign_core::image::srgb_to_linear;
use std::path::{Path, PathBuf};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../hands/tests/fixtures")
}

/// Every photo and frame of the perception fixtures (real, on land).
fn land_images() -> Vec<(String, RgbImage)> {
    let mut out = Vec::new();
    let mut dirs = vec![fixtures()];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == "jpg" || x == "png") {
                out.push((p.display().to_string(), diversign_media::image::open(&p).unwrap()));
            }
        }
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

/// A crude water: each channel dimmed and veiled (`out = in · t + veil` in linear light).
fn veiled(img: &RgbImage, t: [f32; 3], veil: [f32; 3]) -> RgbImage {
    let data = img
        .data
        .chunks_exact(3)
        .flat_map(|p| {
            [0, 1, 2].map(|c| {
                let v = srgb_to_linear(p[c] as f32 / 255.0) * t[c] + veil[c];
                (linear_to_srgb(v.min(1.0)) * 255.0 + 0.5) as u8
            })
        })
        .collect();
    RgbImage::new(img.width, img.height, data).unwrap()
}

/// `img` with ±`amp` grey levels of noise (a fixed pseudo-random pattern).
fn noisy(img: &RgbImage, amp: u32) -> RgbImage {
    noisy_seeded(img, amp, 7)
}

/// [`noisy`] with the pattern of `seed`.
fn noisy_seeded(img: &RgbImage, amp: u32, seed: u64) -> RgbImage {
    let mut rng = diversign_core::rng::SplitMix64(seed);
    let data = img
        .data
        .iter()
        .map(|&v| (v as i32 + rng.below(2 * amp as usize + 1) as i32 - amp as i32).clamp(0, 255) as u8);
    RgbImage::new(img.width, img.height, data.collect()).unwrap()
}

/// The 2nd and 98th percentiles of channel `c`, grey levels.
fn span(img: &RgbImage, c: usize) -> f64 {
    let mut v: Vec<u8> = img.data.iter().skip(c).step_by(3).copied().collect();
    v.sort_unstable();
    (v[v.len() * 98 / 100] as f64) - (v[v.len() * 2 / 100] as f64)
}

#[test]
fn modes_parse_and_unknown_ones_are_named() {
    assert_eq!("auto".parse::<Mode>(), Ok(Mode::Auto));
    assert_eq!("off".parse::<Mode>(), Ok(Mode::Off));
    let e = "sometimes".parse::<Mode>().unwrap_err().to_string();
    assert_eq!(e, "unknown enhance mode \"sometimes\": expected auto, on or off");
}

#[test]
fn auto_leaves_every_land_photo_and_frame_untouched() {
    let imgs = land_images();
    assert!(imgs.len() >= 180, "fixtures: {}", imgs.len());
    let mut c = Conditioner::new(Mode::Auto);
    for (name, img) in &imgs {
        assert!(c.condition(img).is_none(), "{name} judged underwater: {:?}", c.report().stats);
        assert!(!c.report().applied && c.report().stats.cast > 0.84, "{name}");
    }
    let mut off = Conditioner::new(Mode::Off);
    assert!(off.condition(&imgs[0].1).is_none());
}

/// `img` shrunk by an integer `k` (block means) into the middle of a frame of its size painted
/// `wall` (sRGB): a person in front of a coloured wall, farther away.
fn on_wall(img: &RgbImage, k: usize, wall: [u8; 3]) -> RgbImage {
    let (w, h) = (img.width as usize, img.height as usize);
    let (sw, sh) = (w / k, h / k);
    let (ox, oy) = ((w - sw) / 2, (h - sh) / 2);
    let mut data: Vec<u8> = wall.iter().copied().cycle().take(w * h * 3).collect();
    for y in 0..sh {
        for x in 0..sw {
            for c in 0..3 {
                let mut acc = 0u32;
                for yy in 0..k {
                    for xx in 0..k {
                        acc += img.data[((y * k + yy) * w + x * k + xx) * 3 + c] as u32;
                    }
                }
                data[((oy + y) * w + ox + x) * 3 + c] = (acc / (k * k) as u32) as u8;
            }
        }
    }
    RgbImage::new(img.width, img.height, data).unwrap()
}

#[test]
fn a_blue_wall_behind_a_person_on_land_is_not_water() {
    // Walls a signing video or a pool hall has: pale blue, sky blue, pool tile, cyan, grey-blue;
    // the person a third or a half of the frame's side. The wall pulls the frame's red mean down
    // to a third of its green-blue (what open water does), but the darks stay near-neutral.
    let walls = [[170u8, 200, 230], [135, 206, 235], [120, 180, 210], [180, 225, 225], [165, 185, 200]];
    let imgs = land_images();
    let (mut frames, mut judged) = (0, Vec::new());
    let mut c = Conditioner::new(Mode::Auto);
    for (name, img) in imgs.iter().step_by(4) {
        for wall in walls {
            for k in [2, 3] {
                let f = on_wall(img, k, wall);
                frames += 1;
                if c.condition(&f).is_some() {
                    judged.push(format!("{name} {wall:?} 1/{k}: {:?}", c.report().stats));
                }
            }
        }
    }
    assert!(frames >= 450, "{frames}");
    assert!(judged.is_empty(), "{} of {frames} judged underwater: {judged:#?}", judged.len());
    // The same photos in clear, deep-looking water (red at 15 %, a faint blue veil: the cast of
    // the strong branch without the haze) are water.
    let mut missed = Vec::new();
    for (name, img) in imgs.iter().step_by(4) {
        let water = veiled(img, [0.15, 0.55, 0.7], [0.0, 0.012, 0.02]);
        if c.condition(&water).is_none() {
            missed.push(format!("{name}: {:?}", c.report().stats));
        }
    }
    assert!(missed.is_empty(), "{missed:#?}");
    // Black carries no tint: the same waters with black bars over a tenth of the frame at the top
    // and the bottom (a letterbox, a housing's vignette, a black wetsuit) are still water.
    let barred = |img: &RgbImage| {
        let mut out = img.clone();
        let (w, h) = (img.width as usize, img.height as usize);
        for y in (0..h / 10).chain(h - h / 10..h) {
            out.data[y * w * 3..(y + 1) * w * 3].fill(0);
        }
        out
    };
    for (name, img) in imgs.iter().step_by(4) {
        for water in [
            veiled(img, [0.15, 0.55, 0.7], [0.0, 0.012, 0.02]),
            veiled(img, [0.2, 0.45, 0.35], [0.06, 0.22, 0.16]),
        ] {
            if c.condition(&barred(&water)).is_none() {
                missed.push(format!("{name} with bars: {:?}", c.report().stats));
            }
        }
    }
    assert!(missed.is_empty(), "{missed:#?}");
}

#[test]
fn a_veiled_photo_is_judged_underwater_and_brought_back() {
    let land = diversign_media::image::open(&fixtures().join("sparrow/thumbs_up/0.jpg")).unwrap();
    // Green water: red kept at 20 %, green 45 %, blue 35 %, a green-blue veil.
    let water = veiled(&land, [0.2, 0.45, 0.35], [0.06, 0.22, 0.16]);
    let mut c = Conditioner::new(Mode::Auto);
    let out = c.condition(&water).expect("judged underwater").clone();
    let r = *c.report();
    assert!(r.applied && r.looks_underwater && r.stats.cast < 0.6 && r.stats.haze > 0.2, "{r:?}");
    assert!(r.gain[0] > r.gain[1] && r.black[1] > r.black[0], "red raised most, green veil removed: {r:?}");
    for c in 0..3 {
        let (l, w, o) = (span(&land, c), span(&water, c), span(&out, c));
        assert!(w < 0.6 * l && o > 0.8 * l, "channel {c}: contrast {l} on land, {w} veiled, {o} conditioned");
    }
    // Its channel means are balanced again (the photo's own red/green ratio is ≈ 1).
    let means: Vec<f64> = (0..3)
        .map(|c| {
            out.data.iter().skip(c).step_by(3).map(|&v| v as f64).sum::<f64>() / (out.data.len() / 3) as f64
        })
        .collect();
    assert!((means[0] / means[1] - 1.0).abs() < 0.15, "{means:?}");
}

#[test]
fn noise_is_measured_and_asks_for_a_blur_only_when_present() {
    let land = diversign_media::image::open(&fixtures().join("sparrow/peace/0.jpg")).unwrap();
    let water = veiled(&land, [0.25, 0.5, 0.4], [0.05, 0.2, 0.15]);
    let mut c = Conditioner::new(Mode::On);
    c.condition(&water).unwrap();
    let clean = *c.report();
    c.condition(&noisy(&water, 12)).unwrap();
    let n = *c.report();
    assert!(n.noise > 3.0 * clean.noise, "noise {} vs {}", n.noise, clean.noise);
    assert!(
        !clean.half_resolution && n.half_resolution && n.luma_sigma >= 1.0,
        "{} / {}",
        clean.luma_sigma,
        n.luma_sigma
    );
}

#[test]
fn a_stream_switches_with_hysteresis_not_on_one_frame() {
    let land = diversign_media::image::open(&fixtures().join("sparrow/open_palm/0.jpg")).unwrap();
    let water = veiled(&land, [0.2, 0.45, 0.35], [0.06, 0.22, 0.16]);
    let mut c = Conditioner::new(Mode::Auto);
    c.set_stream(true);
    let seq: Vec<bool> = std::iter::repeat_n(&water, 5)
        .chain([&land]) // one land-looking frame in the water: still conditioned
        .chain(std::iter::repeat_n(&land, 6))
        .map(|f| c.condition(f).is_some())
        .collect();
    // Evidence after the water: 1; each land frame takes a fifth of what is left: 0.8, 0.64, 0.51,
    // 0.41, then 0.33 ≤ 0.4 turns it off.
    assert_eq!(seq, [true, true, true, true, true, true, true, true, true, false, false, false]);
    // In image mode each image is judged alone.
    c.set_stream(false);
    assert!(c.condition(&water).is_some() && c.condition(&land).is_none());
}

#[test]
fn parts_can_be_switched_off_for_ablations() {
    let land = diversign_media::image::open(&fixtures().join("sparrow/horns/0.jpg")).unwrap();
    let water = noisy(&veiled(&land, [0.2, 0.45, 0.35], [0.06, 0.22, 0.16]), 12);
    let full = Conditioner::new(Mode::On).condition(&water).unwrap().clone();
    for parts in [
        Parts { backscatter: false, ..Parts::default() },
        Parts { colour: false, ..Parts::default() },
        Parts { luma_blur: false, ..Parts::default() },
    ] {
        let s = Settings { parts, ..Settings::default() };
        let mut c = Conditioner::with_settings(Mode::On, s);
        let out = c.condition(&water).unwrap();
        assert!(out.data != full.data, "{parts:?} changes the result");
        if !parts.colour {
            assert!(c.report().gain.iter().all(|g| *g == c.report().gain[0]), "one gain");
        }
        if !parts.backscatter {
            assert_eq!(c.report().black, [0.0; 3]);
        }
    }
}

#[test]
fn a_noisy_frame_offers_its_stretch_at_full_resolution_beside_the_composition() {
    use diversign_core::image::LazyImage;
    let land = diversign_media::image::open(&fixtures().join("sparrow/peace/0.jpg")).unwrap();
    let water = veiled(&land, [0.25, 0.5, 0.4], [0.05, 0.2, 0.15]);
    let noisy_water = noisy(&water, 12);
    let mut c = Conditioner::new(Mode::On);
    // A clean frame is the stretch at full resolution already: no second view.
    let (_, fine) = c.condition_views(&water).unwrap();
    assert!(fine.is_none());
    assert!(!c.report().half_resolution && !c.report().fine);
    // A noisy one: the composition at half resolution, and beside it the stretch alone, which is
    // what the conditioning gives with its denoising left out (same black points and gains).
    let (half, fine) = c.condition_views(&noisy_water).unwrap();
    let half = half.clone();
    let mut fine = fine.expect("a fine view");
    assert_eq!(fine.size(), (land.width, land.height));
    let fine = fine.get().clone();
    assert!(c.report().half_resolution && c.report().fine, "{:?}", c.report());
    assert_eq!((half.width, half.height), (land.width / 2, land.height / 2));
    let plain = Settings { parts: Parts { denoise: false, ..Parts::default() }, ..Settings::default() };
    let stretched = Conditioner::with_settings(Mode::On, plain).condition(&noisy_water).unwrap().clone();
    assert_eq!((fine.width, fine.height), (land.width, land.height));
    // Lightly denoised: smoother than the stretch alone (neighbours closer), the same levels on
    // the whole (mean within a level); without its blur, the stretch alone.
    let roughness = |img: &RgbImage| -> f64 {
        img.data.windows(4).map(|p| (p[3] as f64 - p[0] as f64).abs()).sum::<f64>() / img.data.len() as f64
    };
    let mean = |img: &RgbImage| img.data.iter().map(|&v| v as f64).sum::<f64>() / img.data.len() as f64;
    assert!(roughness(&fine) < 0.8 * roughness(&stretched), "{} {}", roughness(&fine), roughness(&stretched));
    assert!((mean(&fine) - mean(&stretched)).abs() < 1.0);
    let unblurred = Settings { fine_blur: 0.0, ..Settings::default() };
    let mut c0 = Conditioner::with_settings(Mode::On, unblurred);
    let (_, fine0) = c0.condition_views(&noisy_water).unwrap();
    assert!(fine0.unwrap().get().data == stretched.data, "without its blur, the stretch alone");
    // Off as a part: no second view; the composition unchanged.
    let off = Settings { parts: Parts { fine_view: false, ..Parts::default() }, ..Settings::default() };
    let mut c = Conditioner::with_settings(Mode::On, off);
    let (frame, fine) = c.condition_views(&noisy_water).unwrap();
    assert!(frame.data == half.data && fine.is_none());
    // A land frame under auto: nothing conditioned.
    let mut c = Conditioner::new(Mode::Auto);
    assert!(c.condition_views(&noisy_water).is_some());
    assert!(c.condition_views(&land).is_none() && !c.report().fine);
}

/// The pixels of `img` in `b`.
fn pixels_in(img: &RgbImage, b: &PixelBox) -> Vec<u8> {
    let w = img.width as usize;
    (b.y0 as usize..b.y1 as usize)
        .flat_map(|y| img.data[(y * w + b.x0 as usize) * 3..(y * w + b.x1 as usize) * 3].to_vec())
        .collect()
}

#[test]
fn a_frame_made_where_it_is_read_has_the_pixels_of_the_whole_frame_there() {
    let land = diversign_media::image::open(&fixtures().join("sparrow/peace/0.jpg")).unwrap();
    // Odd sides (the half-resolution plane's last row and column take the chroma of the ones
    // before), a clean and a noisy water, with and without the luma blur.
    let (w, h) = (land.width as usize - 37, land.height as usize - 21);
    let rows = land.data.chunks_exact(land.width as usize * 3).take(h);
    let data = rows.flat_map(|r| r[..w * 3].to_vec()).collect();
    let land = RgbImage::new(w as u32, h as u32, data).unwrap();
    assert_eq!((w / 2 % 2, h / 2 % 2), (1, 1), "{w}×{h}: a half-resolution plane of odd sides");
    let clean = veiled(&land, [0.25, 0.5, 0.4], [0.05, 0.2, 0.15]);
    let rough = noisy(&clean, 12);
    let no_blur = Settings { parts: Parts { luma_blur: false, ..Parts::default() }, ..Settings::default() };
    for (name, water, settings, noisy_plan) in [
        ("clean", &clean, Settings::default(), false),
        ("noisy", &rough, Settings::default(), true),
        ("noisy, no blur", &rough, no_blur, true),
    ] {
        let mut whole = Conditioner::with_settings(Mode::On, settings);
        let (frame, fine) = whole.condition_views(water).unwrap();
        let frame = frame.clone();
        let fine = fine.map(|mut f| f.get().clone());
        assert_eq!(whole.report().half_resolution, noisy_plan, "{name}");
        assert_eq!(fine.is_some(), noisy_plan, "{name}");
        let (w, h) = (frame.width, frame.height);
        // Boxes inside, across tile edges, against every border, one pixel, and beyond the frame.
        let boxes = [
            PixelBox { x0: 40, y0: 33, x1: 101, y1: 90 },
            PixelBox { x0: 0, y0: 0, x1: 1, y1: 1 },
            PixelBox { x0: w - 50, y0: h - 45, x1: w, y1: h },
            PixelBox { x0: 0, y0: h / 2, x1: w, y1: h / 2 + 3 },
            PixelBox { x0: w / 2, y0: 0, x1: w / 2 + 70, y1: h + 500 },
        ];
        let mut lazy = Conditioner::with_settings(Mode::On, settings);
        lazy.check_regions(true);
        let (mut made, lazy_fine) = lazy.condition_frame(water).unwrap();
        assert_eq!(made.size(), (w, h));
        for (i, b) in boxes.iter().enumerate() {
            let got = made.regions(std::slice::from_ref(b));
            let b = PixelBox { x1: b.x1.min(w), y1: b.y1.min(h), ..*b };
            assert!(pixels_in(got, &b) == pixels_in(&frame, &b), "{name}: box {i} {b:?}");
        }
        // Not asked for: not made (the check's magenta), somewhere far from every box.
        let got = made.regions(&[]);
        let far = PixelBox { x0: 0, y0: h - 1, x1: 1, y1: h };
        assert_eq!(pixels_in(got, &far), [255, 0, 255], "{name}: a pixel no box asked for");
        assert!(made.get().data == frame.data, "{name}: the whole frame after some of its regions");
        if let (Some(mut f), Some(whole_fine)) = (lazy_fine, fine) {
            let b = PixelBox { x0: 70, y0: 50, x1: 200, y1: 161 };
            assert!(pixels_in(f.regions(&[b]), &b) == pixels_in(&whole_fine, &b), "{name}: fine view");
            assert!(f.get().data == whole_fine.data, "{name}: the whole fine view");
        }
    }
}

#[test]
fn one_conditioner_makes_frame_after_frame_where_they_are_read_as_whole_ones() {
    // Buffers and tiles kept from frame to frame: noisy, then clean at another size, then noisy
    // again; each frame's regions are its own whole frame's.
    let a = diversign_media::image::open(&fixtures().join("sparrow/peace/0.jpg")).unwrap();
    let b = diversign_media::image::open(
        &fixtures().join("drone/left/027fe9fc-c935-430b-a003-ffe1425efeca_org.jpg"),
    )
    .unwrap();
    assert_ne!((a.width, a.height), (b.width, b.height));
    let rough = noisy(&veiled(&a, [0.25, 0.5, 0.4], [0.05, 0.2, 0.15]), 12);
    let clean = veiled(&b, [0.3, 0.5, 0.45], [0.04, 0.18, 0.15]);
    let mut lazy = Conditioner::new(Mode::On);
    lazy.check_regions(true);
    let mut half = 0;
    for (i, water) in [&rough, &clean, &rough, &clean].into_iter().enumerate() {
        let want = Conditioner::new(Mode::On).condition(water).unwrap().clone();
        let (mut made, _) = lazy.condition_frame(water).unwrap();
        let (w, h) = made.size();
        assert_eq!((w, h), (want.width, want.height), "frame {i}");
        let boxes = [PixelBox { x0: w / 3, y0: h / 4, x1: w / 3 + 90, y1: h / 4 + 77 }];
        let got = made.regions(&boxes);
        assert!(pixels_in(got, &boxes[0]) == pixels_in(&want, &boxes[0]), "frame {i}");
        half += lazy.report().half_resolution as usize;
    }
    assert_eq!(half, 2, "two noisy frames, two clean");
}

/// Mean absolute difference of two images, grey levels.
fn mad(a: &RgbImage, b: &RgbImage) -> f64 {
    a.data.iter().zip(&b.data).map(|(&x, &y)| (x as f64 - y as f64).abs()).sum::<f64>() / a.data.len() as f64
}

#[test]
fn a_still_stream_is_conditioned_from_its_average_and_an_image_never() {
    let land = diversign_media::image::open(&fixtures().join("sparrow/peace/0.jpg")).unwrap();
    let water = veiled(&land, [0.25, 0.5, 0.4], [0.05, 0.2, 0.15]);
    let frames: Vec<RgbImage> = (0..6).map(|t| noisy_seeded(&water, 12, 100 + t)).collect();
    let mut stream = Conditioner::new(Mode::On);
    stream.set_stream(true);
    let mut single =
        Conditioner::with_settings(Mode::On, Settings { average_frames: 1, ..Settings::default() });
    single.set_stream(true);
    let first = stream.condition(&frames[0]).unwrap().clone();
    let first_noise = stream.report().noise;
    assert_eq!(stream.report().averaged, 0.0, "nothing to average on the first frame");
    let (mut got, mut alone) = (first.clone(), first);
    for f in &frames[1..] {
        got = stream.condition(f).unwrap().clone();
        alone = single.condition(f).unwrap().clone();
        assert_eq!(single.report().averaged, 0.0);
    }
    let r = *stream.report();
    assert!(r.averaged > 0.95, "a still scene is averaged nearly everywhere: {}", r.averaged);
    assert!(r.noise < 0.6 * first_noise, "the average's noise {} against one frame's {first_noise}", r.noise);
    let (s_avg, s_one) = (r.luma_sigma, single.report().luma_sigma);
    assert!(s_avg < 0.8 * s_one, "less blur asked for: σ {s_avg} against {s_one} for one frame");
    assert!(got != alone);
    // Perception turns it off while every hand is tracked: not averaged, and when turned back on
    // the average starts again.
    stream.set_averaging(false);
    stream.condition(&frames[1]).unwrap();
    assert_eq!(stream.report().averaged, 0.0);
    stream.set_averaging(true);
    stream.condition(&frames[2]).unwrap();
    assert_eq!(stream.report().averaged, 0.0, "starts again");
    for f in &frames[3..] {
        stream.condition(f).unwrap();
    }
    assert!(stream.report().averaged > 0.95);
    // A cut to another scene is that scene, not a blend with the last one.
    let other = noisy_seeded(&veiled(&land, [0.5, 0.3, 0.2], [0.15, 0.05, 0.1]), 12, 9);
    let cut = stream.condition(&other).unwrap().clone();
    assert!(stream.report().averaged < 0.05, "after a cut: {}", stream.report().averaged);
    let mut fresh = Conditioner::new(Mode::On);
    fresh.set_stream(true);
    fresh.condition(&frames[5]).unwrap();
    let want = fresh.condition(&other).unwrap().clone();
    let far = cut.data.iter().zip(&want.data).filter(|(&a, &b)| a.abs_diff(b) > 8).count() as f64;
    let far = far / cut.data.len() as f64;
    assert!(
        far < 0.05,
        "the cut frame as a stream would condition it, but for {far:.3} of it (mad {:.2})",
        mad(&cut, &want)
    );
    // Images (no stream) are never averaged: the same bytes as without averaging.
    let mut images = Conditioner::new(Mode::On);
    let mut plain =
        Conditioner::with_settings(Mode::On, Settings { average_frames: 1, ..Settings::default() });
    for f in &frames {
        assert!(images.condition(f).unwrap() == plain.condition(f).unwrap());
        assert_eq!(images.report().averaged, 0.0);
    }
}
