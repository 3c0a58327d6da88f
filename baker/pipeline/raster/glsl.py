"""GLSL of the UV-space rasteriser, generated for a channel count (no GL calls here).

The draw program evaluates each face's attributes from barycentrics of the sample's global
position (flat per-face data, see :mod:`baker.pipeline.raster`); the reduce program
averages every ``s × s`` block of covered samples into one texel.
"""

from __future__ import annotations

_XYZW = "xyzw"


def layout(channels: int) -> list[int]:
    """Components of each colour attachment for ``channels`` values + 1 coverage channel.

    RGB32F is not required to be colour-renderable, so a 3-channel remainder uses RGBA.
    """
    total = channels + 1
    comps = [4] * (total // 4)
    rest = total % 4
    if rest:
        comps.append(4 if rest == 3 else rest)
    return comps


def _vec(k: int) -> str:
    return "float" if k == 1 else f"vec{k}"


def face_vectors(groups: int, conservative: bool) -> list[str]:
    """Names of the flat per-face vec4 data passed from the vertex to the fragment shader, in
    vertex-buffer order: the conservative bounding box, and per group of 4 channels a
    (corner 0), d = a1 − a0 and e = a2 − a0."""
    return (["box"] if conservative else []) + [f"{x}{g}" for g in range(groups) for x in "ade"]


def draw_source(channels: int, conservative: bool, owned_ss: int = 0) -> tuple[str, str]:
    """The draw program.  ``owned_ss`` > 0 (the supersampling factor): the last channel
    is the face's owner id, and a sample drawn by a face of its texel's ``prior`` owner
    lies nearer (depth 0.25) than one of another owner's face (0.75): with the depth
    test the owner's faces win their texels' samples whatever the drawing order (a face
    of a neighbouring chart drawn later no longer takes them); without a prior owner
    (−1) every face is at 0.5 and the later one wins."""
    groups = (channels + 3) // 4
    comps = layout(channels)
    flat = face_vectors(groups, conservative)
    vs = ["#version 330 core",
          "in vec4 in_pos;      // xy: drawn corner, zw: origin corner p0 (global samples)",
          "in vec4 in_minv;     // inverse of [p1 - p0, p2 - p0], row-major",
          "uniform vec2 vp_origin; // viewport's lower-left corner in global samples",
          "uniform vec2 scale;     // 2 / viewport size in samples (a power of two)",
          "flat out vec2 v_origin;",
          "flat out vec4 v_minv;"]
    vs += [f"in vec4 in_{x}; flat out vec4 v_{x};" for x in flat]
    vs += ["void main() {",
           "    gl_Position = vec4((in_pos.xy - vp_origin) * scale - 1.0, 0.0, 1.0);",
           "    v_origin = in_pos.zw;",
           "    v_minv = in_minv;"]
    vs += [f"    v_{x} = in_{x};" for x in flat] + ["}"]

    fs = ["#version 330 core",
          "uniform vec2 tile_origin; // the framebuffer's lower-left corner in global samples",
          "flat in vec2 v_origin;",
          "flat in vec4 v_minv;"]
    if owned_ss:
        fs += ["uniform sampler2D prior;  // this tile's texel owners, -1: none"]
    fs += [f"flat in vec4 v_{x};" for x in flat]
    for j, k in enumerate(comps):
        fs += [f"layout(location = {j}) out {_vec(k)} out{j};"]
    fs += ["void main() {",
           "    vec2 p = gl_FragCoord.xy + tile_origin;  // exact: i + 0.5 plus an integer",
           "    vec2 d = p - v_origin;",
           "    vec2 b = vec2(dot(v_minv.xy, d), dot(v_minv.zw, d));"]
    if conservative:
        # Hasselgren et al. 2005 (GPU Gems 2, ch. 42): the expanded triangle is clipped to
        # the half-pixel-expanded bounding box; values are taken at the nearest point of
        # the original triangle (clamped barycentrics) instead of extrapolated.
        fs += ["    if (p.x < v_box.x || p.y < v_box.y || p.x > v_box.z || p.y > v_box.w) discard;",
               "    b = max(b, 0.0);",
               "    float sb = b.x + b.y;",
               "    if (sb > 1.0) b /= sb;"]
    for g in range(groups):
        fs += [f"    vec4 val{g} = v_a{g} + v_d{g} * b.x + v_e{g} * b.y;"]
    if owned_ss:
        fid = f"val{(channels - 1) // 4}.{_XYZW[(channels - 1) % 4]}"
        fs += [f"    float own = texelFetch(prior, ivec2(gl_FragCoord.xy) / {owned_ss}, 0).r;",
               f"    gl_FragDepth = own < 0.0 ? 0.5 : ({fid} == own ? 0.25 : 0.75);"]
    exprs = [f"val{c // 4}.{_XYZW[c % 4]}" for c in range(channels)] + ["1.0"]
    c = 0
    for j, k in enumerate(comps):
        parts = [exprs[c + i] if c + i < len(exprs) else "0.0" for i in range(k)]
        fs += [f"    out{j} = {_vec(k)}({', '.join(parts)});"]
        c += k
    fs += ["}"]
    return "\n".join(vs) + "\n", "\n".join(fs) + "\n"


def reduce_source(channels: int, supersample: int, owned: bool = False) -> tuple[str, str]:
    """The reduce program: every ``S × S`` block of samples → one texel.

    Plain: the mean of the covered samples.  ``owned``: the last attribute channel holds
    each sample's owner id (a chart, exact in float32); the texel's owner is the id in
    the ``prior`` texture where that is ≥ 0, else the id of most covered samples (ties:
    the smaller id), and only the owner's samples are averaged (coverage is their
    fraction); the id channel returns the owner (−1: none).  A texel so never mixes two
    owners' values.
    """
    comps = layout(channels)
    n = len(comps)
    last, cov_comp = n - 1, channels - 4 * (n - 1)
    cov = f"c{last}.{_XYZW[cov_comp]}"
    id_att, id_comp = (channels - 1) // 4, _XYZW[(channels - 1) % 4]
    vs = ("#version 330 core\n"
          "void main() {  // one triangle covering the viewport\n"
          "    vec2 q = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));\n"
          "    gl_Position = vec4(q * 2.0 - 1.0, 0.0, 1.0);\n"
          "}\n")
    fs = ["#version 330 core",
          f"const int S = {supersample};"]
    for j, k in enumerate(comps):
        fs += [f"uniform sampler2D src{j};", f"layout(location = {j}) out {_vec(k)} dst{j};"]
    if owned:
        fs += ["uniform sampler2D prior;  // the owner decided beforehand, -1: none"]

    def each(statement: str) -> str:   # one GLSL line: the statement for every attachment j
        return " ".join(statement.format(j=j) for j in range(n))

    fs += ["void main() {",
           "    ivec2 base = ivec2(gl_FragCoord.xy) * S;"]
    take = f"{cov} > 0.5"
    if owned:
        # the owner: the prior's, else the id of most covered samples (ties: smaller id)
        fs += ["    float own = texelFetch(prior, ivec2(gl_FragCoord.xy), 0).r;",
               "    if (own < 0.0) {",
               "        float most = 0.0;",
               "        for (int i = 0; i < S * S; ++i) {",
               "            vec4 a = texelFetch(src{0}, base + ivec2(i % S, i / S), 0);".format(last),
               "            vec4 ai = texelFetch(src{0}, base + ivec2(i % S, i / S), 0);".format(id_att),
               f"            if (a.{_XYZW[cov_comp]} < 0.5) continue;",
               "            float cnt = 0.0;",
               "            for (int k = 0; k < S * S; ++k) {",
               "                vec4 b = texelFetch(src{0}, base + ivec2(k % S, k / S), 0);".format(last),
               "                vec4 bk = texelFetch(src{0}, base + ivec2(k % S, k / S), 0);".format(id_att),
               f"                if (b.{_XYZW[cov_comp]} > 0.5 && bk.{id_comp} == ai.{id_comp}) cnt += 1.0;",
               "            }",
               f"            if (cnt > most || (cnt == most && ai.{id_comp} < own)) {{ most = cnt; own = ai.{id_comp}; }}",
               "        }",
               "    }"]
        take = f"{cov} > 0.5 && c{id_att}.{id_comp} == own"
    # mean = first taken sample + mean of the differences to it: exact for constants
    fs += ["    float n = 0.0;",
           "    " + each("vec4 r{j} = vec4(0.0); vec4 s{j} = vec4(0.0);"),
           "    for (int y = 0; y < S; ++y) {",
           "        for (int x = 0; x < S; ++x) {",
           "            ivec2 q = base + ivec2(x, y);",
           "            " + each("vec4 c{j} = texelFetch(src{j}, q, 0);"),
           f"            if ({take}) {{",
           "                if (n == 0.0) { " + each("r{j} = c{j};") + " }",
           "                " + each("s{j} += c{j} - r{j};"),
           "                n += 1.0;",
           "            }",
           "        }",
           "    }",
           "    " + each("vec4 m{j} = n > 0.0 ? r{j} + s{j} / n : vec4(0.0);")]
    fs += [f"    m{last}.{_XYZW[cov_comp]} = n / float(S * S);"]
    if owned:
        fs += [f"    m{id_att}.{id_comp} = own;"]
    for j, k in enumerate(comps):
        swz = "" if k == 4 else "." + _XYZW[:k]
        fs += [f"    dst{j} = m{j}{swz};"]
    fs += ["}"]
    return vs, "\n".join(fs) + "\n"
