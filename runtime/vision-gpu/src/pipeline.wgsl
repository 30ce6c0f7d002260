// The BFS-Canny + Harris pipeline of ravs in compute shaders.
//
// Every stage computes what the CPU path (crate `vision`) computes, in the same arithmetic:
// integers for smoothing, gradients, magnitudes, suppression and hysteresis; for Harris the
// same f32 operations in the same order. Rust never fuses a product and a sum into one fma;
// GPU compilers may (NVIDIA's do, lavapipe's do not even where asked), so every product that
// meets an addition goes through `nf`, which they cannot see through. Planes are one u32 per
// pixel, row-major.

struct Params {
    width: u32,
    height: u32,
    stride: u32,
    format: u32,        // 0 grey, 1 RGB (converted to grey as vision::colour::grey)
    radius: u32,        // Gaussian radius
    edge_op: u32,       // 0 Sobel, 1 Kirsch
    norm: u32,          // 0 L2, 1 L1
    hists: u32,         // bit 0: histogram of every magnitude, bit 1: of the smoothed grey
    tiles_x: u32,       // hysteresis tiles
    tiles_y: u32,
    win_radius: u32,    // Harris window radius
    response: u32,      // 0 Harris, 1 Shi-Tomasi
    harris_k: f32,
    quality: f32,
    nms_radius: u32,
    cand_cap: u32,
    edge_cap: u32,
    zero: u32,          // always 0; see nf
    pad1: u32,
    pad2: u32,
    // vision::colour::lightness_table, four levels a word (the lowest byte first)
    lightness: array<vec4<u32>, 16>,
}

// Counters: the edge list length, the candidate count, the largest positive response (as
// bits), the hysteresis pass, the changed flags of the two pass parities, passes run, whether
// the last pass changed anything.
const C_EDGES: u32 = 0u;
const C_CANDS: u32 = 1u;
const C_MAX: u32 = 2u;
const C_PASS: u32 = 3u;
const C_CHANGED: u32 = 4u;
const C_PASSES: u32 = 6u;
const C_LAST: u32 = 7u;

// Histograms: survivors of suppression, every magnitude (both 2 units per bin), smoothed grey
// (16 units, one grey level, per bin).
const BINS: u32 = 1024u;
const H_SURVIVORS: u32 = 0u;
const H_ALL: u32 = 1024u;
const H_GREY: u32 = 2048u;

// Hysteresis states.
const WEAK: u32 = 1u;
const STRONG: u32 = 2u;

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> gauss: array<u32>;
@group(0) @binding(2) var<storage, read> win: array<f32>;
@group(0) @binding(3) var<storage, read> src: array<u32>;
@group(0) @binding(4) var<storage, read_write> hbuf: array<u32>;
@group(0) @binding(5) var<storage, read_write> smoothed: array<u32>;
@group(0) @binding(6) var<storage, read_write> grad: array<u32>;
@group(0) @binding(7) var<storage, read_write> magdir: array<u32>;
@group(0) @binding(8) var<storage, read_write> nms: array<u32>;
@group(0) @binding(9) var<storage, read_write> hist: array<atomic<u32>>;
@group(0) @binding(10) var<storage, read_write> state: array<atomic<u32>>;
@group(0) @binding(11) var<storage, read_write> tflags: array<u32>;
@group(0) @binding(12) var<storage, read_write> counters: array<atomic<u32>>;
@group(0) @binding(13) var<storage, read_write> edgemap: array<u32>;
@group(0) @binding(14) var<storage, read_write> edgelist: array<u32>;
@group(0) @binding(15) var<storage, read_write> tensor: array<f32>;
@group(0) @binding(16) var<storage, read_write> resp: array<f32>;
@group(0) @binding(17) var<storage, read_write> cands: array<u32>;
@group(0) @binding(18) var<storage, read> ctrl: array<u32>;   // low, high thresholds

@group(1) @binding(0) var<storage, read_write> args: array<u32>;  // next pass's workgroups

// The product `p` as an opaque value: XOR with a zero the compiler cannot know, so a following
// addition cannot be contracted with the multiplication into a fused multiply-add.
fn nf(p: f32) -> f32 {
    return bitcast<f32>(bitcast<u32>(p) ^ P.zero);
}

fn clampi(v: i32, n: u32) -> u32 {
    return u32(clamp(v, 0, i32(n) - 1));
}

// Grey level of pixel (x, y) of the input bytes.
fn grey_at(x: u32, y: u32) -> u32 {
    if (P.format == 0u) {
        let i = y * P.stride + x;
        return (src[i >> 2u] >> ((i & 3u) * 8u)) & 255u;
    }
    let i = y * P.stride + 3u * x;
    var c: array<u32, 3>;
    for (var k = 0u; k < 3u; k++) {
        let j = i + k;
        c[k] = (src[j >> 2u] >> ((j & 3u) * 8u)) & 255u;
    }
    let luma = (77u * c[0] + 150u * c[1] + 29u * c[2] + 128u) >> 8u;
    return (P.lightness[luma >> 4u][(luma >> 2u) & 3u] >> ((luma & 3u) * 8u)) & 255u;
}

// ---- Gaussian: integer weights summing to 256, horizontal then vertical, as vision::gaussian.

const ROW: u32 = 256u;
const MAX_R: u32 = 30u;
var<workgroup> row_u: array<u32, ROW + 2u * MAX_R>;

@compute @workgroup_size(256)
fn gauss_h(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let y = wg.y;
    let x0 = wg.x * ROW;
    let r = P.radius;
    for (var j = li; j < ROW + 2u * r; j += ROW) {
        row_u[j] = grey_at(clampi(i32(x0 + j) - i32(r), P.width), y);
    }
    workgroupBarrier();
    let x = x0 + li;
    if (x < P.width) {
        var acc = 0u;
        for (var k = 0u; k <= 2u * r; k++) {
            acc += gauss[k] * row_u[li + k];
        }
        hbuf[y * P.width + x] = acc;
    }
}

@compute @workgroup_size(16, 16)
fn gauss_v(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x >= P.width || id.y >= P.height) {
        return;
    }
    let r = i32(P.radius);
    var acc = 0u;
    for (var k = 0; k <= 2 * r; k++) {
        acc += gauss[k] * hbuf[clampi(i32(id.y) + k - r, P.height) * P.width + id.x];
    }
    smoothed[id.y * P.width + id.x] = (acc + 2048u) >> 12u;
}

// ---- Gradients: Sobel gx, gy (packed i16 pairs), magnitude and sector (packed), histograms.

const TAN22_Q15: i32 = 13573;
const TAN67_Q15: i32 = 79109;

fn sector(gx: i32, gy: i32) -> u32 {
    let ax = abs(gx);
    let ay = abs(gy) << 15u;
    var s = 3u;
    if ((gx ^ gy) >= 0) {
        s = 1u;
    }
    if (ay > TAN67_Q15 * ax) {
        s = 2u;
    }
    if (ay <= TAN22_Q15 * ax) {
        s = 0u;
    }
    return s;
}

fn round_sqrt(n: i32) -> i32 {
    var k = i32(round(sqrt(f32(n))));
    if (n > k * k + k) {
        k += 1;
    }
    if (k > 0 && n <= k * k - k) {
        k -= 1;
    }
    return k;
}

var<workgroup> local_all: array<atomic<u32>, BINS>;
var<workgroup> local_grey: array<atomic<u32>, BINS>;

fn sm(x: u32, y: u32) -> i32 {
    return i32(smoothed[y * P.width + x]);
}

@compute @workgroup_size(16, 16)
fn gradient(@builtin(global_invocation_id) id: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let hists = P.hists;
    if (hists != 0u) {
        for (var i = li; i < BINS; i += 256u) {
            atomicStore(&local_all[i], 0u);
            atomicStore(&local_grey[i], 0u);
        }
        workgroupBarrier();
    }
    let inside = id.x < P.width && id.y < P.height;
    if (inside) {
        let x = id.x;
        let y = id.y;
        let xl = select(x - 1u, 0u, x == 0u);
        let xr = min(x + 1u, P.width - 1u);
        let ya = select(y - 1u, 0u, y == 0u);
        let yc = min(y + 1u, P.height - 1u);
        let a0 = sm(xl, ya); let a1 = sm(x, ya); let a2 = sm(xr, ya);
        let b0 = sm(xl, y);  let b1 = sm(x, y);  let b2 = sm(xr, y);
        let c0 = sm(xl, yc); let c1 = sm(x, yc); let c2 = sm(xr, yc);
        let gx = (a2 + 2 * b2 + c2) - (a0 + 2 * b0 + c0);
        let gy = (c0 - a0) + 2 * (c1 - a1) + (c2 - a2);
        var mag = 0u;
        var dir = 0u;
        if (P.edge_op == 0u) {
            if (P.norm == 0u) {
                mag = u32(round_sqrt(gx * gx + gy * gy));
            } else {
                mag = u32(min(abs(gx) + abs(gy), 65535));
            }
            dir = sector(gx, gy);
        } else {
            // Kirsch: the ring of neighbours clockwise from the top-left.
            let n = array<i32, 8>(a0, a1, a2, b2, c2, c1, c0, b0);
            var total = 0;
            for (var i = 0u; i < 8u; i++) {
                total += n[i];
            }
            var best = -2147483647;
            var best_c = 0u;
            for (var c = 0u; c < 8u; c++) {
                let t = n[(c + 7u) % 8u] + n[c] + n[(c + 1u) % 8u];
                if (t > best) {
                    best = t;
                    best_c = c;
                }
            }
            let resp_k = 8 * best - 3 * total;
            mag = u32(min((max(resp_k, 0) * 4 + 7) / 15, 65535));
            dir = (best_c + 1u) % 4u;
        }
        let p = y * P.width + x;
        grad[p] = (u32(gx) & 0xffffu) | (u32(gy) << 16u);
        magdir[p] = mag | (dir << 16u);
        if ((hists & 1u) != 0u) {
            atomicAdd(&local_all[min(mag >> 5u, BINS - 1u)], 1u);
        }
        if ((hists & 2u) != 0u) {
            atomicAdd(&local_grey[min(u32(b1) >> 4u, BINS - 1u)], 1u);
        }
    }
    if (hists != 0u) {
        workgroupBarrier();
        for (var i = li; i < BINS; i += 256u) {
            let a = atomicLoad(&local_all[i]);
            if (a != 0u) {
                atomicAdd(&hist[H_ALL + i], a);
            }
            let g = atomicLoad(&local_grey[i]);
            if (g != 0u) {
                atomicAdd(&hist[H_GREY + i], g);
            }
        }
    }
}

// ---- Non-maximum suppression along the sector, and the histogram of the survivors.

fn mag_at(x: u32, y: u32) -> u32 {
    return magdir[y * P.width + x] & 0xffffu;
}

// Offsets ahead along each sector; behind is the negation.
fn step_of(s: u32) -> vec2<i32> {
    switch s {
        case 0u: { return vec2<i32>(1, 0); }
        case 1u: { return vec2<i32>(1, 1); }
        case 2u: { return vec2<i32>(0, 1); }
        default: { return vec2<i32>(1, -1); }
    }
}

// The magnitudes behind and ahead of (x, y) along sector `s` (inside the one-pixel frame).
fn along(x: u32, y: u32, s: u32) -> vec2<u32> {
    let d = step_of(s);
    let behind = mag_at(u32(i32(x) - d.x), u32(i32(y) - d.y));
    let ahead = mag_at(u32(i32(x) + d.x), u32(i32(y) + d.y));
    return vec2<u32>(behind, ahead);
}

@compute @workgroup_size(16, 16)
fn suppress(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x >= P.width || id.y >= P.height) {
        return;
    }
    let p = id.y * P.width + id.x;
    var out = 0u;
    if (id.x > 0u && id.y > 0u && id.x + 1u < P.width && id.y + 1u < P.height) {
        let md = magdir[p];
        let m = md & 0xffffu;
        let n = along(id.x, id.y, md >> 16u);
        if (m > n.x && m >= n.y) {
            out = m;
        }
    }
    nms[p] = out;
    if (out != 0u) {
        atomicAdd(&hist[H_SURVIVORS + min(out >> 5u, BINS - 1u)], 1u);
    }
}

// ---- Hysteresis: strong pixels grow through the 8-neighbourhood into weak ones. Each pass
// runs every active 32x32 tile to its own fixpoint in workgroup memory; tiles whose
// neighbourhood changed run again in the next pass, until nothing changes anywhere.

const TILE: u32 = 32u;
const HALO: u32 = 34u;
var<workgroup> tile_s: array<u32, HALO * HALO>;
var<workgroup> changed_now: atomic<u32>;
var<workgroup> changed_ever: atomic<u32>;
var<workgroup> go_on: u32;
var<workgroup> tile_active: u32;

@compute @workgroup_size(16, 16)
fn hyst_init(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x >= P.width || id.y >= P.height) {
        return;
    }
    let p = id.y * P.width + id.x;
    let v = nms[p];
    var s = 0u;
    if (v >= ctrl[1]) {
        s = STRONG;
    } else if (v >= ctrl[0]) {
        s = WEAK;
    }
    atomicStore(&state[p], s);
}

@compute @workgroup_size(16, 16)
fn hyst_pass(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let pass_no = atomicLoad(&counters[C_PASS]);
    let ntiles = P.tiles_x * P.tiles_y;
    let t = wg.y * P.tiles_x + wg.x;
    let prev = ((pass_no + 1u) & 1u) * ntiles;
    if (li == 0u) {
        var a = 0u;
        if (pass_no == 0u) {
            a = 1u;
        } else {
            for (var dy = -1; dy <= 1; dy++) {
                for (var dx = -1; dx <= 1; dx++) {
                    let nx = i32(wg.x) + dx;
                    let ny = i32(wg.y) + dy;
                    if (nx >= 0 && ny >= 0 && nx < i32(P.tiles_x) && ny < i32(P.tiles_y)) {
                        a |= tflags[prev + u32(ny) * P.tiles_x + u32(nx)];
                    }
                }
            }
        }
        tile_active = a;
        atomicStore(&changed_ever, 0u);
    }
    let run = workgroupUniformLoad(&tile_active);
    let x0 = i32(wg.x * TILE) - 1;
    let y0 = i32(wg.y * TILE) - 1;
    if (run != 0u) {
        for (var i = li; i < HALO * HALO; i += 256u) {
            let gx = x0 + i32(i % HALO);
            let gy = y0 + i32(i / HALO);
            var v = 0u;
            if (gx >= 0 && gy >= 0 && gx < i32(P.width) && gy < i32(P.height)) {
                v = atomicLoad(&state[u32(gy) * P.width + u32(gx)]);
            }
            tile_s[i] = v;
        }
        loop {
            if (li == 0u) {
                atomicStore(&changed_now, 0u);
            }
            workgroupBarrier();
            for (var k = 0u; k < 4u; k++) {
                let q = li + k * 256u;
                let c = (q / TILE + 1u) * HALO + q % TILE + 1u;
                if (tile_s[c] == WEAK) {
                    let n = tile_s[c - HALO - 1u] | tile_s[c - HALO] | tile_s[c - HALO + 1u]
                        | tile_s[c - 1u] | tile_s[c + 1u]
                        | tile_s[c + HALO - 1u] | tile_s[c + HALO] | tile_s[c + HALO + 1u];
                    if ((n & STRONG) != 0u) {
                        tile_s[c] = STRONG;
                        atomicStore(&changed_now, 1u);
                        atomicStore(&changed_ever, 1u);
                    }
                }
            }
            workgroupBarrier();
            if (li == 0u) {
                go_on = atomicLoad(&changed_now);
            }
            if (workgroupUniformLoad(&go_on) == 0u) {
                break;
            }
        }
        for (var k = 0u; k < 4u; k++) {
            let q = li + k * 256u;
            let gx = u32(x0 + 1) + q % TILE;
            let gy = u32(y0 + 1) + q / TILE;
            if (gx < P.width && gy < P.height && tile_s[(q / TILE + 1u) * HALO + q % TILE + 1u] == STRONG) {
                atomicStore(&state[gy * P.width + gx], STRONG);
            }
        }
    }
    workgroupBarrier();
    if (li == 0u) {
        let ever = atomicLoad(&changed_ever);
        tflags[(pass_no & 1u) * ntiles + t] = ever;
        if (ever != 0u) {
            atomicStore(&counters[C_CHANGED + (pass_no & 1u)], 1u);
        }
    }
}

// Between passes: the next pass runs on every tile if this one changed anything, else on none.
@compute @workgroup_size(1)
fn hyst_arm() {
    let p = atomicLoad(&counters[C_PASS]);
    let changed = atomicLoad(&counters[C_CHANGED + (p & 1u)]);
    atomicStore(&counters[C_CHANGED + ((p + 1u) & 1u)], 0u);
    atomicStore(&counters[C_PASS], p + 1u);
    atomicStore(&counters[C_LAST], changed);
    if (changed != 0u) {
        atomicAdd(&counters[C_PASSES], 1u);
        args[0] = P.tiles_x;
        args[1] = P.tiles_y;
    } else {
        args[0] = 0u;
        args[1] = 0u;
    }
    args[2] = 1u;
}

// The packed edge map (255 per edge byte) and the compact list of edge pixels: the pixel with
// its sector in bits 26..27, and the magnitudes behind, at and ahead of it for the sub-pixel fit.
@compute @workgroup_size(256)
fn hyst_finish(@builtin(global_invocation_id) id: vec3<u32>) {
    let word = id.y * 65535u * 256u + id.x;
    let n = P.width * P.height;
    if (word * 4u >= n) {
        return;
    }
    var packed = 0u;
    for (var k = 0u; k < 4u; k++) {
        let p = word * 4u + k;
        if (p < n && atomicLoad(&state[p]) == STRONG) {
            packed |= 255u << (8u * k);
            let x = p % P.width;
            let y = p / P.width;
            let md = magdir[p];
            let s = md >> 16u;
            let n = along(x, y, s);
            let slot = atomicAdd(&counters[C_EDGES], 1u);
            if (slot < P.edge_cap) {
                edgelist[3u * slot] = p | (s << 26u);
                edgelist[3u * slot + 1u] = n.x | ((md & 0xffffu) << 16u);
                edgelist[3u * slot + 2u] = n.y;
            }
        }
    }
    edgemap[word] = packed;
}

// ---- Harris: products of the Sobel gradients (in grey levels), a separable Gaussian window,
// the response, its maximum, and the peaks above the quality floor.

const MAX_WR: u32 = 30u;
var<workgroup> prod: array<f32, 3u * (ROW + 2u * MAX_WR)>;

fn grad_xy(p: u32) -> vec2<f32> {
    let v = grad[p];
    let gx = i32(v << 16u) >> 16u;
    let gy = i32(v) >> 16u;
    return vec2<f32>(f32(gx) * 0.0625, f32(gy) * 0.0625);
}

@compute @workgroup_size(256)
fn harris_h(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let y = wg.y;
    let x0 = wg.x * ROW;
    let r = P.win_radius;
    let span = ROW + 2u * r;
    for (var j = li; j < span; j += ROW) {
        let g = grad_xy(y * P.width + clampi(i32(x0 + j) - i32(r), P.width));
        prod[j] = g.x * g.x;
        prod[span + j] = g.x * g.y;
        prod[2u * span + j] = g.y * g.y;
    }
    workgroupBarrier();
    let x = x0 + li;
    if (x >= P.width) {
        return;
    }
    let n = P.width * P.height;
    let interior = P.width > 2u * r && x >= r && x + r < P.width;
    for (var ch = 0u; ch < 3u; ch++) {
        let b = ch * span + li;   // prod[b + k] is column clamp(x + k - r)
        var a: f32;
        if (interior) {
            a = nf(win[r] * prod[b + r]);
            for (var k = 0u; k < r; k++) {
                a = a + nf(win[k] * (prod[b + k] + prod[b + 2u * r - k]));
            }
        } else {
            a = 0.0;
            for (var k = 0u; k <= 2u * r; k++) {
                a = a + nf(win[k] * prod[b + k]);
            }
        }
        tensor[ch * n + y * P.width + x] = a;
    }
}

// sqrt rounded to nearest as the CPU's is: GPU square roots may be a few ulp off, so of the
// floats around the estimate take the one whose square is nearest x. The estimate stays unless
// a neighbour is strictly nearer, so a device whose fma rounds twice keeps its own root.
fn sqrt_rn(x: f32) -> f32 {
    let s = sqrt(x);
    if (x <= 0.0) {
        return s;
    }
    var best = s;
    var err = abs(fma(s, s, -x));
    for (var d = -2; d <= 2; d++) {
        let c = bitcast<f32>(u32(i32(bitcast<u32>(s)) + d));
        let e = abs(fma(c, c, -x));
        if (e < err) {
            best = c;
            err = e;
        }
    }
    return best;
}

@compute @workgroup_size(16, 16)
fn harris_v(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x >= P.width || id.y >= P.height) {
        return;
    }
    let r = i32(P.win_radius);
    let n = P.width * P.height;
    var m: array<f32, 3>;
    for (var ch = 0u; ch < 3u; ch++) {
        let base = ch * n + id.x;
        var a = nf(win[r] * tensor[base + id.y * P.width]);
        for (var k = 0; k < r; k++) {
            let lo = tensor[base + clampi(i32(id.y) - r + k, P.height) * P.width];
            let hi = tensor[base + clampi(i32(id.y) + r - k, P.height) * P.width];
            a = a + nf(win[k] * (lo + hi));
        }
        m[ch] = a;
    }
    var v: f32;
    // As the CPU: a·c - b·b - k·(a + c)·(a + c), and 0.5·(a + c) - sqrt(h·h + b·b).
    if (P.response == 0u) {
        let t = m[0] + m[2];
        v = (nf(m[0] * m[2]) - nf(m[1] * m[1])) - nf(nf(P.harris_k * t) * t);
    } else {
        let h = 0.5 * (m[0] - m[2]);
        v = nf(0.5 * (m[0] + m[2])) - sqrt_rn(nf(h * h) + nf(m[1] * m[1]));
    }
    resp[id.y * P.width + id.x] = v;
    if (v > 0.0) {
        atomicMax(&counters[C_MAX], bitcast<u32>(v));
    }
}

@compute @workgroup_size(16, 16)
fn harris_peaks(@builtin(global_invocation_id) id: vec3<u32>) {
    let x = id.x;
    let y = id.y;
    if (x == 0u || y == 0u || x + 1u >= P.width || y + 1u >= P.height) {
        return;
    }
    let max_bits = atomicLoad(&counters[C_MAX]);
    if (max_bits == 0u) {
        return;
    }
    let floor_v = P.quality * bitcast<f32>(max_bits);
    let v = resp[y * P.width + x];
    if (v <= floor_v) {
        return;
    }
    // The unique maximum of its window: above earlier pixels in raster order, at least equal
    // to later ones.
    let r = i32(P.nms_radius);
    let y0 = max(i32(y) - r, 0);
    let y1 = min(i32(y) + r, i32(P.height) - 1);
    let x0 = max(i32(x) - r, 0);
    let x1 = min(i32(x) + r, i32(P.width) - 1);
    for (var ny = y0; ny <= y1; ny++) {
        for (var nx = x0; nx <= x1; nx++) {
            let q = resp[u32(ny) * P.width + u32(nx)];
            let earlier = ny < i32(y) || (ny == i32(y) && nx < i32(x));
            if (q > v || (q == v && earlier)) {
                return;
            }
        }
    }
    let slot = atomicAdd(&counters[C_CANDS], 1u);
    if (slot >= P.cand_cap) {
        return;
    }
    let o = 12u * slot;
    cands[o] = x | (y << 16u);
    for (var j = 0u; j < 3u; j++) {
        for (var i = 0u; i < 3u; i++) {
            cands[o + 1u + 3u * j + i] = bitcast<u32>(resp[(y + j - 1u) * P.width + x + i - 1u]);
        }
    }
}
