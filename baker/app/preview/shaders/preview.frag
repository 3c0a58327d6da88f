#version 330
uniform sampler2D u_base;
uniform sampler2D u_normal;
uniform sampler2D u_occ;
uniform sampler2D u_rough;
uniform vec3 u_base_factor;
uniform vec3 u_nscale;
uniform vec3 u_nbias;
uniform int u_use_normal;
uniform int u_occ_ch;
uniform float u_occ_strength;
uniform int u_rough_ch;
uniform int u_metal_ch;
uniform int u_metal_tex;
uniform float u_rough_factor;
uniform float u_metal_factor;
uniform vec3 u_eye;
uniform vec3 u_key_dir;
uniform vec3 u_fill_dir;
in vec3 v_pos;
in vec3 v_nrm;
in vec4 v_tan;
in vec2 v_uv;
out vec4 f_color;

void main() {
    vec3 n = normalize(v_nrm);
    vec3 t = v_tan.xyz - n * dot(n, v_tan.xyz);
    float w = v_tan.w < 0.0 ? -1.0 : 1.0;
    if (!gl_FrontFacing) { n = -n; }
    if (u_use_normal != 0 && dot(t, t) > 1e-12) {
        t = normalize(t);
        vec3 b = cross(normalize(v_nrm), t) * w;
        vec3 ts = texture(u_normal, v_uv).rgb * u_nscale + u_nbias;
        vec3 nn = t * ts.x + b * ts.y + normalize(v_nrm) * ts.z;
        if (dot(nn, nn) > 1e-12) {
            n = normalize(nn);
            if (!gl_FrontFacing) { n = -n; }
        }
    }
    vec3 base = texture(u_base, v_uv).rgb * u_base_factor;     // linear (sRGB texture)
    vec4 rm = texture(u_rough, v_uv);
    float rough = clamp(rm[u_rough_ch] * u_rough_factor, 0.03, 1.0);
    float metal = clamp((u_metal_tex != 0 ? rm[u_metal_ch] : 1.0) * u_metal_factor, 0.0, 1.0);
    float occ_tex = texture(u_occ, v_uv)[u_occ_ch];
    float occ = 1.0 + u_occ_strength * (occ_tex - 1.0);

    vec3 v = normalize(u_eye - v_pos);
    vec3 diffuse_color = base * (1.0 - metal);
    vec3 f0 = mix(vec3(0.04), base, metal);
    float a2 = rough * rough * rough * rough;
    float shininess = clamp(2.0 / max(a2, 1e-4) - 2.0, 1.0, 4096.0);
    float spec_norm = (shininess + 8.0) / (8.0 * 3.14159265);

    vec3 color = vec3(0.0);
    vec3 dirs[2] = vec3[2](u_key_dir, u_fill_dir);
    float power[2] = float[2](2.6, 0.7);
    for (int i = 0; i < 2; ++i) {
        vec3 l = dirs[i];
        float nl = max(dot(n, l), 0.0);
        vec3 h = normalize(l + v);
        float nh = max(dot(n, h), 0.0);
        float spec = spec_norm * pow(nh, shininess) * (1.0 - 0.7 * rough);
        color += power[i] * nl * (diffuse_color / 3.14159265 * 3.14159265 * 0.32
                                  + f0 * min(spec, 50.0) * 0.25);
    }
    color += 0.22 * occ * (diffuse_color + 0.5 * f0);
    color *= mix(1.0, occ, 0.6);    // occlusion darkens direct light a little too
    f_color = vec4(color, 1.0);
}
