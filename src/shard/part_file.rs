//! Part files: a shard's result as an OpenEXR image (the layout is in the
//! parent module's docs), written atomically and read back with every
//! header field and the checksum checked before the sums are used.

use super::*;
const ATTR_PREFIX: &str = "kdray.";
const CHANNELS: [&str; 3] = ["R", "G", "B"];
/// Each pixel's sample count (u32), in parts of adaptive renders only.
const SAMPLES_CHANNEL: &str = "samples";

fn sum_channel(c: usize, limb: usize) -> String {
    format!("sum.{}.{limb}", CHANNELS[c])
}

/// Writes `part` to `path` (an `.exr`), atomically: a temporary sibling
/// renamed into place, so a killed job never leaves a half part.
pub fn write_part(path: &Path, part: &Part) -> anyhow::Result<()> {
    use exr::prelude::*;
    let w = part.width as usize;
    let rows = part.region.rows.len();
    if part.sums.len() != w * rows {
        bail!("internal: a part of {} sums for {w}×{rows} pixels", part.sums.len());
    }
    let n = part.region.samples.len() as u32;
    if !part.samples.is_empty() && part.samples.len() != part.sums.len() {
        bail!(
            "internal: a part of {} sample counts for {} sums",
            part.samples.len(),
            part.sums.len()
        );
    }
    let count = |i: usize| part.samples.get(i).copied().unwrap_or(n);
    let mut channels: Vec<AnyChannel<FlatSamples>> = (0..3)
        .map(|c| {
            AnyChannel::new(
                CHANNELS[c],
                FlatSamples::F32(
                    part.sums
                        .iter()
                        .enumerate()
                        .map(|(i, s)| crate::accum::mean(s.0[c], count(i)))
                        .collect(),
                ),
            )
        })
        .collect();
    if !part.samples.is_empty() {
        channels.push(AnyChannel::new(SAMPLES_CHANNEL, FlatSamples::U32(part.samples.clone())));
    }
    for c in 0..3 {
        for limb in 0..4 {
            let words = part.sums.iter().map(|s| s.limbs()[c * 4 + limb]).collect();
            channels.push(AnyChannel::new(sum_channel(c, limb).as_str(), FlatSamples::U32(words)));
        }
    }
    let mut attrs = LayerAttributes::named("kdray part");
    attrs.layer_position = Vec2(0, part.region.rows.start as i32);
    let mut meta = |k: &str, v: String| {
        attrs.other.insert(
            exr_text(&format!("{ATTR_PREFIX}{k}")),
            AttributeValue::Text(exr_text(&v)),
        );
    };
    meta("identity", part.identity.clone());
    meta("shard", part.spec.to_string());
    meta("shard_by", part.spec.by.name().into());
    meta("spp", part.spp.to_string());
    meta(
        "samples",
        format!("{}..{}", part.region.samples.start, part.region.samples.end),
    );
    meta("rows", format!("{}..{}", part.region.rows.start, part.region.rows.end));
    meta("rendered_on", part.rendered_on.clone());
    meta("scene", part.scene.clone());
    meta("settings", part.settings.clone());
    meta("checksum", checksum(part));
    let layer = Layer::new(
        (w, rows),
        attrs,
        Encoding::SMALL_LOSSLESS,
        AnyChannels::sort(channels.into()),
    );
    let mut image = exr::image::Image::from_layer(layer);
    image.attributes.display_window = IntegerBounds::new((0, 0), (w, part.height as usize));
    let tmp = path.with_extension("exr.partial");
    image
        .write()
        .to_file(&tmp)
        .map_err(|e| anyhow!("{}: cannot write the part: {e}", path.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot move the part into place at {}", path.display()))
}

/// Reads a part file written by [`write_part`]; every problem (not an EXR,
/// truncated, not a kdray part, inconsistent fields, a checksum that does
/// not match) is an error naming `path`. The header is read and checked
/// first ([`read_part_header`]), so no pixel memory is allocated from an
/// unchecked size.
pub fn read_part(path: &Path) -> Result<Part> {
    let (header, sum) = read_header_inner(path).with_context(|| format!("{}", path.display()))?;
    read_sums(path, header, &sum).with_context(|| format!("{}", path.display()))
}

/// A part's header (every field of [`Part`] but `sums`, which is empty),
/// checked: the kdray attributes, a consistent shard, sizes within
/// [`crate::scene::MAX_IMAGE_SIDE`], and the 15 channels of a part.
pub fn read_part_header(path: &Path) -> Result<Part> {
    Ok(read_header_inner(path)
        .with_context(|| format!("{}", path.display()))?
        .0)
}

/// exr's `Text` for `s`, which must be Latin-1 (exr panics otherwise):
/// other characters are written as `\u{…}` escapes.
fn exr_text(s: &str) -> exr::prelude::Text {
    exr::prelude::Text::new_or_none(s).unwrap_or_else(|| {
        let ascii: String = s.chars().flat_map(|c| c.escape_default()).collect();
        exr::prelude::Text::new_or_none(ascii).expect("ASCII is Latin-1")
    })
}

/// The header and its checksum attribute.
fn read_header_inner(path: &Path) -> anyhow::Result<(Part, String)> {
    // First: opening a FIFO for reading would block until a writer comes.
    crate::image::check_input_file(path, "part")?;
    use exr::prelude::*;
    let meta = exr::meta::MetaData::read_from_file(path, true).map_err(|e| {
        anyhow!("cannot read it as an EXR part ({e}): a damaged or truncated file? render the shard again")
    })?;
    let [h] = &meta.headers[..] else {
        bail!("a kdray part has one layer, this file {}", meta.headers.len());
    };
    let attr = |k: &str| -> anyhow::Result<String> {
        match h.own_attributes.other.get(&exr_text(&format!("{ATTR_PREFIX}{k}"))) {
            Some(AttributeValue::Text(t)) => Ok(t.to_string()),
            _ => bail!(
                "not a kdray part: no `{ATTR_PREFIX}{k}` attribute (render parts with `kdray render --shard K/N -o part.exr`)"
            ),
        }
    };
    let num = |k: &str| -> anyhow::Result<u32> {
        let v = attr(k)?;
        v.parse()
            .map_err(|_| anyhow!("attribute {ATTR_PREFIX}{k} = `{v}` is not a whole number"))
    };
    let range = |k: &str| -> anyhow::Result<std::ops::Range<u32>> {
        let v = attr(k)?;
        let (a, b) = v
            .split_once("..")
            .ok_or_else(|| anyhow!("attribute {ATTR_PREFIX}{k} = `{v}` is not a range a..b"))?;
        match (a.parse(), b.parse()) {
            (Ok(a), Ok(b)) if a < b => Ok(a..b),
            _ => bail!("attribute {ATTR_PREFIX}{k} = `{v}` is not a non-empty range a..b"),
        }
    };
    let identity = attr("identity")?;
    if identity.len() != 64 || !identity.bytes().all(|b| b.is_ascii_hexdigit()) {
        bail!("attribute {ATTR_PREFIX}identity is not a BLAKE3 hash (64 hex digits)");
    }
    let by_name = attr("shard_by")?;
    let by = ShardBy::parse(&by_name).ok_or_else(|| anyhow!("unknown shard_by `{by_name}`"))?;
    let spec = ShardSpec::parse(&attr("shard")?, by).map_err(|e| anyhow!(e))?;
    let spp = num("spp")?;
    let (samples, rows) = (range("samples")?, range("rows")?);
    let dw = h.shared_attributes.display_window;
    let max = crate::scene::MAX_IMAGE_SIDE as usize;
    if dw.position != Vec2(0, 0) || dw.size.x() == 0 || dw.size.y() == 0 || dw.size.x() > max || dw.size.y() > max {
        bail!(
            "its image ({}×{} at {:?}) is not 1 to {max} pixels a side from 0,0",
            dw.size.x(),
            dw.size.y(),
            dw.position
        );
    }
    let (width, height) = (dw.size.x() as u32, dw.size.y() as u32);
    let region = Region {
        samples,
        rows,
        cols: 0..width,
        keep_sums: true,
    };
    let settings = RenderSettings {
        width,
        height,
        spp,
        ..Default::default()
    };
    // Adaptive parts (their sample counts differ by tile) split by whole
    // tile rows.
    let adaptive = h.channels.list.iter().any(|ch| ch.name.to_string() == SAMPLES_CHANNEL);
    let want = spec.region_for(&settings, adaptive)?;
    if want != region {
        bail!(
            "shard {spec} by {} of a {width}×{height}, {spp}-spp render covers samples {:?} and rows {:?}, this part says {:?} and {:?}",
            by.name(),
            want.samples,
            want.rows,
            region.samples,
            region.rows
        );
    }
    if h.own_attributes.layer_position != Vec2(0, region.rows.start as i32)
        || h.layer_size != Vec2(width as usize, region.rows.len())
    {
        bail!(
            "its pixels (data window at {:?}, {}×{}) are not its rows {:?} at the full width {width}",
            h.own_attributes.layer_position,
            h.layer_size.x(),
            h.layer_size.y(),
            region.rows
        );
    }
    let mut want_channels: Vec<String> = CHANNELS.iter().map(|c| c.to_string()).collect();
    want_channels.extend((0..3).flat_map(|c| (0..4).map(move |l| sum_channel(c, l))));
    for name in &want_channels[3..] {
        let ok = h
            .channels
            .list
            .iter()
            .any(|ch| ch.name.to_string() == *name && ch.sample_type == SampleType::U32);
        if !ok {
            bail!("channel {name} (exact sums, u32) is missing");
        }
    }
    if adaptive {
        want_channels.push(SAMPLES_CHANNEL.into());
    }
    if h.channels.list.len() != want_channels.len() {
        bail!(
            "it has {} channels, a part {}",
            h.channels.list.len(),
            want_channels.len()
        );
    }
    let part = Part {
        identity,
        spec,
        width,
        height,
        spp,
        region,
        sums: Vec::new(),
        // Filled by `read_sums`; one count marks an adaptive part here.
        samples: if adaptive { vec![0] } else { Vec::new() },
        rendered_on: attr("rendered_on")?,
        scene: attr("scene")?,
        // Parts of older builds have none (their identity differs anyway).
        settings: attr("settings").unwrap_or_default(),
    };
    Ok((part, attr("checksum")?))
}

/// The pixels of a part whose header is `header`, checked against the
/// `stored` checksum over header and sums.
fn read_sums(path: &Path, mut header: Part, stored: &str) -> anyhow::Result<Part> {
    use exr::prelude::*;
    // Pedantic: a missing chunk is an error, not zeros.
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .all_layers()
        .all_attributes()
        .pedantic()
        .from_file(path)
        .map_err(|e| {
            anyhow!("cannot read it as an EXR part ({e}): a damaged or truncated file? render the shard again")
        })?;
    let [layer] = &image.layer_data[..] else {
        bail!("a kdray part has one layer, this file {}", image.layer_data.len());
    };
    let pixels = header.region.pixels(header.width);
    if layer.size.area() != pixels {
        bail!("it holds {} pixels, its header {pixels}", layer.size.area());
    }
    let mut limbs = vec![[0u32; 12]; pixels];
    for c in 0..3 {
        for limb in 0..4 {
            let name = sum_channel(c, limb);
            let ch = layer
                .channel_data
                .list
                .iter()
                .find(|ch| ch.name.to_string() == name)
                .ok_or_else(|| anyhow!("channel {name} (exact sums) is missing"))?;
            let FlatSamples::U32(words) = &ch.sample_data else {
                bail!("channel {name} is not u32");
            };
            if words.len() != pixels {
                bail!("channel {name} has {} values for {pixels} pixels", words.len());
            }
            for (s, &w) in limbs.iter_mut().zip(words) {
                s[c * 4 + limb] = w;
            }
        }
    }
    header.sums = limbs.iter().map(|w| PixelSum::from_limbs(w)).collect();
    if !header.samples.is_empty() {
        let ch = layer
            .channel_data
            .list
            .iter()
            .find(|ch| ch.name.to_string() == SAMPLES_CHANNEL)
            .ok_or_else(|| anyhow!("channel {SAMPLES_CHANNEL} is missing"))?;
        let FlatSamples::U32(counts) = &ch.sample_data else {
            bail!("channel {SAMPLES_CHANNEL} is not u32");
        };
        if counts.len() != pixels || counts.iter().any(|&c| c > header.region.samples.len() as u32) {
            bail!(
                "channel {SAMPLES_CHANNEL} does not hold a count of at most {} for each pixel",
                header.spp
            );
        }
        header.samples = counts.clone();
    }
    if checksum(&header) != stored {
        bail!("its header or sums do not match their checksum: the file is damaged (render the shard again)");
    }
    Ok(header)
}

/// BLAKE3 (hex) of the header fields a merge relies on and of the sums'
/// limbs: a part's own integrity check (`rendered_on` and `scene` are for
/// messages and not covered).
fn checksum(p: &Part) -> String {
    let mut h = blake3::Hasher::new();
    h.update(
        format!(
            "{} {} {} {} {}x{} {:?} {:?}\n",
            p.identity,
            p.spec,
            p.spec.by.name(),
            p.spp,
            p.width,
            p.height,
            p.region.samples,
            p.region.rows
        )
        .as_bytes(),
    );
    for s in &p.sums {
        for w in s.limbs() {
            h.update(&w.to_le_bytes());
        }
    }
    // Adaptive parts only: the checksum of a uniform part is unchanged.
    if !p.samples.is_empty() {
        h.update(b"samples");
        h.update(bytemuck::cast_slice(&p.samples));
    }
    h.finalize().to_hex().to_string()
}
