//! The cylindrical shape: peripheral displacement (eq:wkrel generalised) and a triangle mesh.

/// Transverse displacement of the peripheral point at polar angle `psi_rad` of a disk of
/// radius `radius_m` bent into a cylinder of curvature `k_per_m` about axis `phi_rad`:
/// `w = (1 − cos(k L cos(ψ − φ)))/k`, written as `2 sin²(x/2)/k` with x = k L cos(ψ−φ) so it
/// stays exact for k → 0 (w → 0) and keeps the sign of k.
pub fn peripheral_displacement_m(k_per_m: f64, phi_rad: f64, radius_m: f64, psi_rad: f64) -> f64 {
    displacement_at_m(
        k_per_m,
        phi_rad,
        radius_m * psi_rad.cos(),
        radius_m * psi_rad.sin(),
    )
}

/// Transverse displacement of the material point (x, y) (flat-disk coordinates, m) on the
/// cylinder `k e(φ)⊗e(φ)`: `w = 2 sin²(k ξ/2)/k` with ξ = x cos φ + y sin φ.
pub fn displacement_at_m(k_per_m: f64, phi_rad: f64, x_m: f64, y_m: f64) -> f64 {
    let (s, c) = phi_rad.sin_cos();
    let xi = x_m * c + y_m * s;
    let half = 0.5 * k_per_m * xi;
    if half == 0.0 {
        return 0.0;
    }
    // 2 sin²(h)/k = ξ sin(h) · (sin h / h)
    xi * half.sin() * (half.sin() / half)
}

/// Polar angle of the paper's point A: the peripheral point on the x₁ axis (ψ = 0), whose
/// displacement is the measured w⁽ᵃ⁾ of Table 1 in configuration (a) (φ = 0).
pub const POINT_A_PSI_RAD: f64 = 0.0;

/// 3-D position of the material point (x, y) of the disk on the inextensible cylinder
/// (exact isometry: arc length along e(φ) is preserved), m.
pub fn embed_point_m(k_per_m: f64, phi_rad: f64, x_m: f64, y_m: f64) -> [f64; 3] {
    let (s, c) = phi_rad.sin_cos();
    let xi = x_m * c + y_m * s;
    let eta = -x_m * s + y_m * c;
    let (u, w) = if k_per_m == 0.0 {
        (xi, 0.0)
    } else {
        let ang = k_per_m * xi;
        (
            ang.sin() / k_per_m,
            displacement_at_m(k_per_m, 0.0, xi, 0.0),
        )
    };
    [u * c - eta * s, u * s + eta * c, w]
}

/// A triangle mesh of the bent disk: `rings` concentric rings of `sectors` points plus the
/// centre. Returns (vertices, triangle indices).
pub fn disk_mesh(
    k_per_m: f64,
    phi_rad: f64,
    radius_m: f64,
    rings: usize,
    sectors: usize,
) -> (Vec<[f64; 3]>, Vec<u32>) {
    let rings = rings.max(1);
    let sectors = sectors.max(3);
    let mut vertices = Vec::with_capacity(1 + rings * sectors);
    vertices.push(embed_point_m(k_per_m, phi_rad, 0.0, 0.0));
    for i in 1..=rings {
        let r = radius_m * i as f64 / rings as f64;
        for j in 0..sectors {
            let psi = std::f64::consts::TAU * j as f64 / sectors as f64;
            vertices.push(embed_point_m(
                k_per_m,
                phi_rad,
                r * psi.cos(),
                r * psi.sin(),
            ));
        }
    }
    let idx = |ring: usize, j: usize| -> u32 {
        if ring == 0 {
            0
        } else {
            (1 + (ring - 1) * sectors + j % sectors) as u32
        }
    };
    let mut indices = Vec::with_capacity(3 * sectors * (2 * rings - 1));
    for j in 0..sectors {
        indices.extend_from_slice(&[idx(0, 0), idx(1, j), idx(1, j + 1)]);
    }
    for ring in 1..rings {
        for j in 0..sectors {
            let (a, b, c, d) = (
                idx(ring, j),
                idx(ring, j + 1),
                idx(ring + 1, j),
                idx(ring + 1, j + 1),
            );
            indices.extend_from_slice(&[a, c, d, a, d, b]);
        }
    }
    (vertices, indices)
}
