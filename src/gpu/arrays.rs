//! The scene as GPU rows ([`super::layout`]): primitives, materials, the
//! emitter table, textures and the environment map converted from a
//! [`Scene`], the checks that keep every index the shader follows in
//! bounds, and the uniform block of a render.

use super::layout::*;
use crate::kdtree::KdTree;
use crate::math::Vec3;
use crate::scene::{AreaFrame, Bsdf, CameraFrame, Light, Material, RenderSettings, Scene};
use bytemuck::{Pod, Zeroable};

/// The scene as GPU arrays, a row per primitive, material and light (any
/// of them may be empty: [`nonempty_bytes`] pads at upload). The shader
/// never reads past the real rows: the primitive and emitter counts travel
/// in [`Uniforms`], and [`SceneArrays::check_indices`] keeps every material
/// and normal index in range.
pub struct SceneArrays {
    pub triangles: Vec<GpuTriangle>,
    pub normals: Vec<GpuNormals>,
    pub spheres: Vec<GpuSphere>,
    pub materials: Vec<GpuMaterial>,
    /// How many of `lights`' rows are the scene's lights (what Whitted
    /// kernels read).
    pub num_lights: u32,
    /// The emitter table: `num_lights` scene lights, then one
    /// [`LIGHT_PRIM`] row per emissive primitive (read by path kernels
    /// only).
    pub lights: Vec<GpuLight>,
    /// The environment map's width, height and rotation's `cos`, `sin`
    /// (`0, 0, 1, 0` without one).
    pub environment: (u32, u32, f32, f32),
}

/// The texture buffers of a textured scene (`shaders/textures.wgsl`):
/// texture coordinates per triangle, [`TEX_SLOTS`] texture headers per material and the
/// texels of every texture. A scene without textures gets one zeroed
/// element of each (bindings cannot be empty), which no kernel reads.
pub struct TextureArrays {
    pub uvs: Vec<GpuUvs>,
    pub textures: Vec<GpuTexture>,
    pub texels: Vec<u32>,
}

impl TextureArrays {
    /// The arrays of `scene`. Fails, before allocating them, when the
    /// texels need more than `max_binding` bytes (one storage binding) or
    /// a texture's texel count disagrees with its size.
    pub fn new(scene: &Scene, max_binding: u64) -> Result<Self, String> {
        if !scene.uses_textures() {
            return Ok(TextureArrays {
                uvs: vec![GpuUvs::zeroed()],
                textures: vec![GpuTexture::zeroed()],
                texels: vec![0],
            });
        }
        let uvs = scene
            .triangles
            .iter()
            .map(|t| {
                let uv = t.uv.unwrap_or_default();
                GpuUvs {
                    uv0: uv[0].to_array(),
                    uv1: uv[1].to_array(),
                    uv2: uv[2].to_array(),
                }
            })
            .collect();
        // Where each texture starts (textures shared by materials are stored once).
        let mut starts = Vec::with_capacity(scene.textures.len());
        let mut words = 0u64;
        for t in &scene.textures {
            if t.texels.len() as u64 != t.width as u64 * t.height as u64 || t.width == 0 {
                return Err(format!(
                    "texture {} has {} texels for {}×{}",
                    t.name,
                    t.texels.len(),
                    t.width,
                    t.height
                ));
            }
            starts.push(words);
            words += 2 * t.texels.len() as u64;
        }
        if 4 * words > max_binding.min(4 * u32::MAX as u64) {
            return Err(format!(
                "the textures need {:.1} MiB of GPU storage (8 bytes a texel, {} texels), more than the {:.1} MiB \
                 one buffer binding may have: use --backend cpu, or smaller images",
                (4 * words) as f64 / 1048576.0,
                words / 2,
                max_binding as f64 / 1048576.0
            ));
        }
        let mut texels = Vec::with_capacity(words as usize);
        for t in &scene.textures {
            texels.extend(t.texels.iter().enumerate().flat_map(|(i, c)| {
                // Bits 16-31 of the second word: the alpha channel
                // (0xffff where the texture has none).
                let a = t.alpha.get(i).copied().unwrap_or(u16::MAX) as u32;
                [c[0] as u32 | (c[1] as u32) << 16, c[2] as u32 | a << 16]
            }));
        }
        // TEX_SLOTS headers per material: base colour, metallic-roughness,
        // emission.
        let header = |r: Option<crate::scene::TextureRef>| match r {
            Some(r) if (r.texture as usize) < scene.textures.len() => {
                let t = &scene.textures[r.texture as usize];
                let x = r.transform;
                GpuTexture {
                    offset: starts[r.texture as usize] as u32,
                    width: t.width,
                    height: t.height,
                    wrap: t.wrap[0].code() | t.wrap[1].code() << 2,
                    xform_u: [x.u[0], x.u[1], x.u[2], 0.0],
                    xform_v: [x.v[0], x.v[1], x.v[2], 0.0],
                }
            }
            _ => GpuTexture::zeroed(),
        };
        let textures = scene
            .materials
            .iter()
            .flat_map(|m| {
                let base = m.texture.map(|texture| crate::scene::TextureRef {
                    texture,
                    transform: m.maps.base_transform,
                });
                let mut normal = header(m.normal_map());
                normal.xform_u[3] = m.maps.normal.map_or(1.0, |n| n.scale);
                [
                    header(base),
                    header(m.maps.metal_rough),
                    header(m.maps.emission),
                    normal,
                ]
            })
            .collect();
        Ok(TextureArrays {
            uvs: pad_nonempty(uvs),
            textures: pad_nonempty(textures),
            texels: pad_nonempty(texels),
        })
    }
}

fn a3(v: Vec3) -> [f32; 3] {
    v.to_array()
}

/// The bytes of `rows` as a storage buffer holds them: one zeroed row for
/// none (wgpu rejects zero-size bindings; no count or index the shader
/// follows reaches it).
pub fn nonempty_bytes<T: Pod>(rows: &[T]) -> std::borrow::Cow<'_, [u8]> {
    if rows.is_empty() {
        std::borrow::Cow::Owned(bytemuck::bytes_of(&T::zeroed()).to_vec())
    } else {
        std::borrow::Cow::Borrowed(bytemuck::cast_slice(rows))
    }
}

fn pad_nonempty<T: Pod>(mut v: Vec<T>) -> Vec<T> {
    if v.is_empty() {
        v.push(T::zeroed());
    }
    v
}

/// The GGX α of a rough metal or glass (`cpu::microfacet::alpha_of`, the
/// same bits as the CPU's), 0 for every other BSDF (smooth: delta).
fn rough_alpha(b: &Bsdf) -> f32 {
    match *b {
        Bsdf::Metal { roughness, .. } | Bsdf::Glass { roughness, .. } if roughness > 0.0 => {
            crate::cpu::microfacet::alpha_of(roughness)
        }
        // Never 0: the smallest α for roughness 0 (`cpu::pbr`).
        Bsdf::Pbr { roughness, .. } => crate::cpu::microfacet::alpha_of(roughness),
        _ => 0.0,
    }
}

/// Converts one material (its BSDF and emission).
pub fn gpu_material(m: &Material) -> GpuMaterial {
    let (color, kind, specular, param) = match m.bsdf {
        Bsdf::Diffuse { albedo } => (albedo, MAT_DIFFUSE, Vec3::ZERO, 0.0),
        Bsdf::Glossy {
            albedo,
            specular,
            exponent,
        } => (albedo, MAT_GLOSSY, specular, exponent),
        Bsdf::Metal {
            reflectance, fresnel, ..
        } => (
            reflectance,
            if fresnel { MAT_METAL } else { MAT_MIRROR },
            Vec3::ZERO,
            0.0,
        ),
        Bsdf::Glass { ior, tint, .. } => (tint, MAT_GLASS, Vec3::ZERO, ior),
        Bsdf::Pbr {
            base_color,
            metallic,
            roughness,
            ior,
            transmission,
            thin_walled,
        } => (
            base_color,
            MAT_PBR,
            // specular.z: the transmission factor, negated for a volume's
            // refracting dielectric (pbr.wgsl; -0 and 0 both: none).
            Vec3::new(
                metallic,
                roughness,
                if thin_walled { transmission } else { -transmission },
            ),
            ior,
        ),
    };
    GpuMaterial {
        color: a3(color),
        kind,
        specular: a3(specular),
        param,
        emission: a3(m.emission),
        alpha: rough_alpha(&m.bsdf),
        alpha_mode: m.maps.alpha.gpu().0,
        alpha_cutoff: m.maps.alpha.gpu().1,
        alpha_factor: m.maps.alpha.gpu().2,
        alpha_pad: 0,
    }
}

/// The path integrator's emitter table ([`crate::lights::LightSampler`], row for row):
/// the CDF and probability on each of the scene's lights, then one
/// [`LIGHT_PRIM`] row per emissive primitive, whose triangle flags or
/// sphere field point back at its row.
fn emitter_table(scene: &Scene, lights: &mut Vec<GpuLight>, triangles: &mut [GpuTriangle], spheres: &mut [GpuSphere]) {
    use crate::lights::{Emitter, LightSampler};
    let sampler = LightSampler::for_scene(scene, AreaFrame::of_lights(&scene.lights));
    let nt = triangles.len() as u32;
    for (row, (emitter, cdf, prob)) in sampler.rows().enumerate() {
        match emitter {
            Emitter::Light(i) => {
                debug_assert_eq!(i as usize, row);
                lights[i as usize].cdf = cdf;
                lights[i as usize].prob = prob;
            }
            Emitter::Prim(prim) => {
                // Fits the 30 bits: a storage binding (at most 4 GiB) holds
                // fewer than 2^30 48-byte triangles.
                let mark = row as u32 + 1;
                if prim < nt {
                    triangles[prim as usize].flags |= mark << TRI_EMITTER_SHIFT;
                } else {
                    spheres[(prim - nt) as usize].emitter = mark;
                }
                lights.push(GpuLight {
                    kind: LIGHT_PRIM,
                    cdf,
                    prob,
                    prim,
                    ..GpuLight::zeroed()
                });
            }
        }
    }
}

/// Converts one light. A degenerate area light (zero area) gets a zero
/// normal, so the shader's front-face test (`dot(d, n) < 0`) never hits it
/// and its sampled contribution is zero: no NaN ever reaches the GPU.
pub fn gpu_light(l: &Light) -> GpuLight {
    match *l {
        Light::Point { position, intensity } => GpuLight {
            position: a3(position),
            kind: LIGHT_POINT,
            emission: a3(intensity),
            ..GpuLight::zeroed()
        },
        Light::Area(a) => {
            // The reference's own frame (normal, area, hit-test axes).
            let f = a.frame();
            GpuLight {
                position: a3(a.corner),
                kind: LIGHT_AREA,
                edge_u: a3(a.edge_u),
                area: f.area,
                edge_v: a3(a.edge_v),
                den_u: f.den_u,
                emission: a3(a.radiance),
                den_v: f.den_v,
                normal: a3(f.normal),
                axis_u: a3(f.axis_u),
                axis_v: a3(f.axis_v),
                ..GpuLight::zeroed()
            }
        }
    }
}

impl SceneArrays {
    /// Flattens the scene's primitives, materials and lights (primitive id =
    /// triangle index, then `num_triangles + sphere index`, as in
    /// [`Scene::primitive_count`]).
    pub fn new(scene: &Scene) -> Self {
        let mut normals = Vec::new();
        // Texture coordinates are read only in a textured scene, where the
        // uv buffer has a row for every triangle (`TextureArrays`).
        let textured = scene.uses_textures();
        // Tangent rows only where a normal map is read (`Triangle::tangents`
        // come with normals and texture coordinates).
        let normal_mapped = textured && scene.uses_normal_maps();
        let triangles: Vec<GpuTriangle> = scene
            .triangles
            .iter()
            .map(|t| {
                let (idx, flags) = match t.normals {
                    Some(n) => {
                        let tangents = t.tangents.filter(|_| normal_mapped && t.uv.is_some());
                        normals.push(GpuNormals {
                            n0: a3(n[0]),
                            tangent_row: tangents.is_some() as u32,
                            n1: a3(n[1]),
                            n2: a3(n[2]),
                            ..GpuNormals::zeroed()
                        });
                        let idx = (normals.len() - 1) as u32;
                        if let Some(ts) = tangents {
                            normals.push(GpuNormals {
                                n0: a3(ts[0].truncate()),
                                tangent_row: ts[0].w.to_bits(),
                                n1: a3(ts[1].truncate()),
                                pad1: ts[1].w.to_bits(),
                                n2: a3(ts[2].truncate()),
                                pad2: ts[2].w.to_bits(),
                            });
                        }
                        (idx, TRI_FLAG_SMOOTH)
                    }
                    None => (NO_NORMALS, 0),
                };
                GpuTriangle {
                    v0: a3(t.v[0]),
                    material: t.material,
                    v1: a3(t.v[1]),
                    normals: idx,
                    v2: a3(t.v[2]),
                    flags: flags | if textured && t.uv.is_some() { TRI_FLAG_UV } else { 0 },
                }
            })
            .collect();
        let spheres: Vec<GpuSphere> = scene
            .spheres
            .iter()
            .map(|s| GpuSphere {
                center: a3(s.center),
                radius: s.radius,
                material: s.material,
                ..GpuSphere::zeroed()
            })
            .collect();
        let materials: Vec<GpuMaterial> = scene.materials.iter().map(gpu_material).collect();
        let mut triangles = triangles;
        let mut spheres = spheres;
        let mut lights: Vec<GpuLight> = scene.lights.iter().map(gpu_light).collect();
        let num_lights = lights.len() as u32;
        // Built whatever the integrator (the viewer switches it without a
        // new upload); Whitted kernels read the first `num_lights` rows
        // only. Emissive primitives are visited only when some material
        // emits, so other scenes pay one pass over their lights.
        emitter_table(scene, &mut lights, &mut triangles, &mut spheres);
        let environment = match &scene.environment {
            Some(m) => (m.width, m.height, m.rotation.0, m.rotation.1),
            None => (0, 0, 1.0, 0.0),
        };
        SceneArrays {
            environment,
            num_lights,
            triangles,
            normals,
            spheres,
            materials,
            lights,
        }
    }

    /// Checks every index the shader will follow, so that no buffer access
    /// can go out of bounds whatever the runtime-check setting: material
    /// indices, normal indices, and (with [`check_tree`]) the tree's child
    /// and primitive indices.
    pub fn check_indices(&self) -> Result<(), String> {
        let nm = self.materials.len() as u32;
        for (i, t) in self.triangles.iter().enumerate() {
            if t.material >= nm {
                return Err(format!("triangle {i}: material {} out of range ({nm})", t.material));
            }
            if t.normals != NO_NORMALS && t.normals as usize >= self.normals.len() {
                return Err(format!("triangle {i}: normal index {} out of range", t.normals));
            }
            if t.normals != NO_NORMALS
                && self.normals[t.normals as usize].tangent_row != 0
                && t.normals as usize + 1 >= self.normals.len()
            {
                return Err(format!("triangle {i}: tangent row {} out of range", t.normals + 1));
            }
        }
        for (i, s) in self.spheres.iter().enumerate() {
            if s.material >= nm {
                return Err(format!("sphere {i}: material {} out of range ({nm})", s.material));
            }
        }
        Ok(())
    }
}

/// Checks that every node index, leaf range and primitive id of `tree` is in
/// bounds for `prim_count` primitives and that `max_depth` bounds the actual
/// depth (which is what sizes the shader's traversal stack).
pub fn check_tree(tree: &KdTree, prim_count: usize) -> Result<(), String> {
    let n = tree.nodes.len();
    if n == 0 {
        return Err("k-d tree has no nodes".into());
    }
    if let Some(&p) = tree.prim_indices.iter().find(|&&p| p as usize >= prim_count) {
        return Err(format!("k-d tree references primitive {p} of {prim_count}"));
    }
    // Depth-first walk with explicit depths.
    let mut stack = vec![(0usize, 0u32)];
    let mut visited = 0usize;
    while let Some((i, depth)) = stack.pop() {
        visited += 1;
        if visited > n {
            return Err("k-d tree has a cycle".into());
        }
        if depth > tree.max_depth {
            return Err(format!(
                "k-d node {i} at depth {depth} exceeds max_depth {}",
                tree.max_depth
            ));
        }
        let node = tree.nodes[i];
        if node.is_leaf() {
            let end = node.prim_offset() as usize + node.prim_count() as usize;
            if end > tree.prim_indices.len() {
                return Err(format!(
                    "k-d leaf {i}: range ends at {end} > {}",
                    tree.prim_indices.len()
                ));
            }
        } else {
            let above = node.above_child() as usize;
            if i + 1 >= n || above >= n || above <= i {
                return Err(format!("k-d node {i}: child index out of range"));
            }
            stack.push((i + 1, depth + 1));
            stack.push((above, depth + 1));
        }
    }
    Ok(())
}

/// The multiplier that permutes the `rows` workgroup rows of a dispatch:
/// workgroup row `r` shades tile row `(r * stride) % rows`.
///
/// llvmpipe splits a dispatch into one contiguous block of workgroups per
/// worker thread (`lp_cs_tpool`: `iter_per_thread = iters / threads`, no
/// work stealing). Unpermuted, the first thread on two cores gets the top
/// half of the image and the other the bottom, and a cheap sky above an
/// expensive model leaves one core idle for much of each dispatch. A stride
/// near `rows / φ` (the golden-ratio sequence) spreads every contiguous
/// block of workgroup rows evenly over the image. It is coprime with `rows`,
/// so the map is a bijection; on GPUs with many cores it only reorders.
pub fn workgroup_row_stride(rows: u32) -> u32 {
    if rows <= 2 {
        return 1;
    }
    fn gcd(mut a: u32, mut b: u32) -> u32 {
        while b != 0 {
            (a, b) = (b, a % b);
        }
        a
    }
    // The coprime stride nearest to rows / φ (1 is coprime with anything).
    let ideal = rows as f64 * 0.618_034;
    (1..rows)
        .filter(|&s| gcd(s, rows) == 1)
        .min_by(|&a, &b| (a as f64 - ideal).abs().total_cmp(&(b as f64 - ideal).abs()))
        .unwrap_or(1)
}

/// The constant part of the uniform block for a render.
pub fn base_uniforms(frame: &CameraFrame, settings: &RenderSettings, arrays: &SceneArrays, tree: &KdTree) -> Uniforms {
    // An empty tree has infinite (empty) bounds; the shader skips traversal
    // when there are no primitives, so finite zeros stand in for them.
    let (bmin, bmax) = if tree.bounds.is_empty() {
        (Vec3::ZERO, Vec3::ZERO)
    } else {
        (tree.bounds.min, tree.bounds.max)
    };
    Uniforms {
        eye: a3(frame.eye),
        tan_half_w: frame.tan_half_w,
        forward: a3(frame.forward),
        tan_half_h: frame.tan_half_h,
        right: a3(frame.right),
        width: settings.width,
        up: a3(frame.up),
        height: settings.height,
        background: a3(settings.background),
        sample_clamp: settings.sample_clamp.unwrap_or(0.0),
        bounds_min: a3(bmin),
        sample_offset: 0,
        bounds_max: a3(bmax),
        samples_in_pass: 0,
        max_depth: settings.max_depth,
        seed: settings.seed,
        light_samples: settings.light_samples,
        shadows_through_glass: settings.shadows_through_glass as u32,
        num_triangles: arrays.triangles.len() as u32,
        num_spheres: arrays.spheres.len() as u32,
        num_lights: arrays.num_lights,
        num_emitters: arrays.lights.len() as u32,
        tile_x: 0,
        tile_y: 0,
        tile_w: 0,
        tile_h: 0,
        // The identity permutation; the renderer sets it per pass.
        row_stride: 1,
        loop_budget: u32::MAX,
        accum_y0: 0,
        accum_rows: settings.height,
        ray_first: 0,
        ray_count: 0,
        rays_per_invocation: 1,
        status_token: 0,
        env_width: arrays.environment.0,
        env_height: arrays.environment.1,
        env_cos: arrays.environment.2,
        env_sin: arrays.environment.3,
        // The renderer sets the pass, its samples and copies per dispatch.
        block_x0: 0,
        block_y0: 0,
        block_step_x: 1,
        block_step_y: 1,
        pass_rows: 0,
        sample_end: 0,
        accum_copy_words: 0,
        accum_status: 0,
    }
}

/// The environment buffer of `scene` (`shaders/environment.wgsl`, binding
/// 14): texel `(x, y)` at `y · width + x` as (radiance, the row's inclusive
/// conditional CDF at `x`), then one row per image row with the marginal
/// CDF in x. One zeroed row without a map (bindings cannot be empty).
pub fn environment_rows(scene: &Scene) -> Vec<[f32; 4]> {
    let Some(m) = &scene.environment else {
        return vec![[0.0; 4]];
    };
    let mut rows: Vec<[f32; 4]> = m
        .texels
        .iter()
        .zip(&m.conditional)
        .map(|(t, &c)| [t.x, t.y, t.z, c])
        .collect();
    rows.extend(m.marginal.iter().map(|&c| [c, 0.0, 0.0, 0.0]));
    rows
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The row permutation is a bijection for every tile height the CLI
    /// allows (16384 rows = 2048 workgroup rows), and every half and quarter
    /// of the workgroup rows (what llvmpipe gives one of 2 or 4 threads)
    /// reaches into every quarter of the image with a mean near its middle,
    /// not one band of it.
    #[test]
    fn row_permutation_is_a_bijection_that_spreads_each_block() {
        for rows in 1..=2048u32 {
            let s = workgroup_row_stride(rows);
            let tile = |r: u32| (r as u64 * s as u64 % rows as u64) as u32;
            let mut seen = vec![false; rows as usize];
            for r in 0..rows {
                let t = tile(r) as usize;
                assert!(!seen[t], "rows {rows}, stride {s}: tile row {t} twice");
                seen[t] = true;
            }
            if rows < 16 {
                continue;
            }
            for threads in [2u32, 4] {
                let block = rows / threads;
                for k in 0..threads {
                    let tiles: Vec<u32> = (k * block..(k + 1) * block).map(tile).collect();
                    // Unpermuted, block 0 of 2 has mean 0.25 and of 4, 0.125.
                    let mean = tiles.iter().map(|&t| t as f64).sum::<f64>() / block as f64 / rows as f64;
                    let tol = 0.5 / (block as f64).sqrt();
                    assert!(
                        (mean - 0.5).abs() < tol,
                        "rows {rows}, {threads} threads, block {k}: mean {mean}"
                    );
                    if block >= 8 {
                        for q in 0..4 {
                            assert!(
                                tiles.iter().any(|&t| t * 4 / rows == q),
                                "rows {rows}, {threads} threads, block {k}: nothing in quarter {q}"
                            );
                        }
                    }
                }
            }
        }
    }
}
