// The material model of nodeibl/algo/material.py; one SHADER_* define selects the shader.
#include "lights.glsl"
in vec3 vWorld;
in vec3 vNormal;
out vec4 fragColor;

uniform vec3 eye;
uniform samplerCube specMap;   // environment seen in reflections and refractions
uniform samplerCube diffMap;   // irradiance, E/pi units
uniform samplerCube preLo;     // prefiltered chain: the two levels around the roughness
uniform samplerCube preHi;
uniform float preT;
uniform sampler2D brdfLut;     // split-sum (A, B): u = N.V, v = roughness
uniform bool useIrr;
uniform vec3 albedo;
uniform float weight;
uniform float fresnelScale;
uniform float fresnelPower;
uniform float eta;
uniform vec3 etaRGB;
uniform float roughness;
uniform float metallic;
uniform float blinnExponent;
#ifdef TWO_INTERFACE
uniform sampler2D backPos;   // the mesh's nearest back face per pixel: world position, w = coverage
uniform sampler2D backNrm;   // its outward normal
uniform sampler2D frontPos;  // the nearest front face, likewise (followed after a total internal reflection)
uniform sampler2D frontNrm;
uniform mat4 viewProj;
uniform float exitRange;     // the longest chord through the mesh (its bounding-box diagonal)
uniform vec3 envMean;        // the environment's mean radiance (material.py `mean_radiance`)
#endif

// FRESNEL_DIELECTRIC (a define, not a uniform: llvmpipe would run both branches of a uniform `if`)
// selects the exact unpolarised reflectance; otherwise the seed's empirical term (equation 7).
float dielectricFresnel(float cosIn, float e) {
    float ci = clamp(cosIn, 0.0, 1.0);
    float sin2t = e * e * (1.0 - ci * ci);
    if (sin2t > 1.0) return 1.0;
    float ct = sqrt(1.0 - sin2t);
    float rs = (e * ci - ct) / max(e * ci + ct, 1e-12);
    float rp = (ci - e * ct) / max(ci + e * ct, 1e-12);
    return 0.5 * (rs * rs + rp * rp);
}

float fresnel(float cosIn, float e) {
#ifdef FRESNEL_DIELECTRIC
    return dielectricFresnel(cosIn, e);
#else
    float x = clamp(1.0 - cosIn, 0.0, 1.0);
    return clamp((1.0 - fresnelScale) + fresnelScale * pow(x, fresnelPower), 0.0, 1.0);
#endif
}

// Blinn-Phong lobe without the normalisation; H = 0 (light straight along the view ray) gives 0, not NaN.
float blinn(vec3 N, vec3 L, vec3 I) {
    vec3 h = L - I;
    return pow(max(dot(N, h), 0.0) * inversesqrt(max(dot(h, h), 1e-30)), blinnExponent);
}

vec3 env(vec3 d) { return texture(specMap, d).rgb; }

#ifdef TWO_INTERFACE
// Exit of the ray P1 + d T1 travelling inside the mesh: the first d where the point lies behind the back
// face the camera sees at its pixel, found by a 16-step march over the
// chord length and 6 bisections. Exact for convex meshes up to the march; nearest exit otherwise.
const int MARCH = 16;
const int BISECT = 6;
bool behindBack(vec3 P, out vec3 B, out vec3 N, out bool covered) {
    vec4 c = viewProj * vec4(P, 1.0);
    vec2 uv = c.xy / c.w * 0.5 + 0.5;
    // bilinear over the covered texels (the targets are cleared to 0, so w is the covered share)
    vec4 b = texture(backPos, uv);
    N = texture(backNrm, uv).xyz;
    covered = b.w > 0.25 && all(greaterThanEqual(uv, vec2(0.0))) && all(lessThanEqual(uv, vec2(1.0)));
    B = b.xyz / max(b.w, 1e-6);
    // a point inside projects inside the silhouette, but pixel centres near it can miss: keep marching
    return covered && dot(P - eye, P - eye) >= dot(B - eye, B - eye);
}

#ifdef TIR_HOPS
// Whether P lies outside the mesh as its nearest front and back faces at P's pixel tell (exact for convex
// meshes): behind the back face, before the front one, or off the silhouette (`covered` false). N is the
// normal of the face it passed, or (inside) of the nearer of the two, which the ray leaves through next.
bool outsideMesh(vec3 P, out vec3 N, out bool covered) {
    vec4 c = viewProj * vec4(P, 1.0);
    vec2 uv = c.xy / c.w * 0.5 + 0.5;
    vec4 b = texture(backPos, uv);
    vec4 f = texture(frontPos, uv);
    covered = b.w > 0.25 && f.w > 0.25 && all(greaterThanEqual(uv, vec2(0.0))) && all(lessThanEqual(uv, vec2(1.0)));
    vec3 B = b.xyz / max(b.w, 1e-6), F = f.xyz / max(f.w, 1e-6);
    float dp = length(P - eye), db = length(B - eye), df = length(F - eye);
    bool behind = dp >= db, before = dp <= df;
    N = behind || (!before && db - dp < dp - df) ? texture(backNrm, uv).xyz : texture(frontNrm, uv).xyz;
    return !covered || behind || before;
}

// The next exit of the inside ray P + s d (material.py `exit_radiance`'s `leave`): the march of
// `throughMesh` against both faces; false where none is found (the light is then taken as trapped).
bool leaveMesh(inout vec3 P, vec3 d, out vec3 n) {
    vec3 N;
    bool covered;
    float lo = 0.0, hi = -1.0;
    for (int k = 1; k <= MARCH; ++k) {
        float s = exitRange * float(k) / float(MARCH);
        if (outsideMesh(P + d * s, N, covered)) { hi = s; lo = exitRange * float(k - 1) / float(MARCH); break; }
    }
    if (hi < 0.0) return false;
    for (int k = 0; k < BISECT; ++k) {
        float mid = 0.5 * (lo + hi);
        if (outsideMesh(P + d * mid, N, covered)) hi = mid; else lo = mid;
    }
    outsideMesh(P + d * hi, N, covered);
    if (!covered) outsideMesh(P + d * lo, N, covered);  // off the silhouette: the face nearest inside it
    if (!covered) return false;
    P += d * lo;  // just inside the exit, where the next hop starts
    n = normalize(N);
    if (dot(n, d) <= 0.0) n = -n;
    return true;
}
#endif

// Radiance entering the eye through a refracting closed mesh (the part past the front interface):
// material.py `exit_radiance`. At the exit (found by the march) the share 1 - F leaves along T and F
// reflects inside. On a sphere each of INTERNAL further hits is taken on the sphere touching the mesh at
// the exit (every hit at the same angle: exact), and what is left after them leaves at the next hit. On
// any other mesh (TIR_HOPS) each further hit is found by `leaveMesh` (exact for convex meshes, where the
// sphere fit was not: flat faces send light past the critical angle, which reflects it all), up to HOPS
// of them or until less than TRAPPED_CUT is left inside; what is left shows envMean, the environment's
// mean radiance (energy-conserving; the seed's env(R2) there made an icosahedron 2.9x too bright). F is
// the exact dielectric term whatever `fresnel` says: the empirical one would jump from its bias to 1
// at the critical angle. Falls back to env(T1) where no back face was recorded.
const int INTERNAL = 3;
const int HOPS = 4;  // material.py TRAPPED_HOPS
const float TRAPPED_CUT = 0.05;  // material.py TRAPPED_CUT
vec3 throughMesh(vec3 P1, vec3 T1, float e, vec3 R) {
    if (dot(T1, T1) == 0.0) return env(R);
    vec3 B, N2;
    bool covered;
    float lo = 0.0, hi = -1.0;
    for (int k = 1; k <= MARCH; ++k) {
        float d = exitRange * float(k) / float(MARCH);
        if (behindBack(P1 + T1 * d, B, N2, covered)) { hi = d; lo = exitRange * float(k - 1) / float(MARCH); break; }
    }
    if (hi < 0.0) return env(T1);
    for (int k = 0; k < BISECT; ++k) {
        float mid = 0.5 * (lo + hi);
        if (behindBack(P1 + T1 * mid, B, N2, covered)) hi = mid; else lo = mid;
    }
    // the exit's normal: the back face at the exit, or just inside it where the exit is at the silhouette
    behindBack(P1 + T1 * hi, B, N2, covered);
    if (!covered) behindBack(P1 + T1 * lo, B, N2, covered);
    if (!covered) return env(T1);
    vec3 n = normalize(N2);
    if (dot(n, T1) <= 0.0) n = -n;  // outward at the exit: the ray leaves through it
    vec3 d = T1;
#ifdef TIR_HOPS
    // any mesh but a sphere: every further hit is found by the march (exact for convex meshes), up to HOPS
    // of them, until all but 5 % has left; what is left shows envMean
    vec3 P = P1 + T1 * lo, acc = vec3(0.0);  // just inside the exit
    float w = 1.0;
    for (int k = 0; k <= HOPS; ++k) {
        vec3 T = refract(d, -n, 1.0 / e);
        if (dot(T, T) > 0.0) {
            float F = dielectricFresnel(clamp(dot(d, n), 0.0, 1.0), 1.0 / e);
            acc += (w * (1.0 - F)) * env(T);
            w *= F;
        }
        d = reflect(d, -n);
        if (w < TRAPPED_CUT || k == HOPS || !leaveMesh(P, d, n)) break;
    }
    return acc + w * envMean;
#else
    vec3 T2 = refract(d, -n, 1.0 / e);
    if (dot(T2, T2) == 0.0) return envMean;  // a sphere never gets here (TIR_HOPS is left out for one)
    float c = clamp(dot(d, n), 0.0, 1.0);
    float F = dielectricFresnel(c, 1.0 / e);
    vec3 acc = vec3(0.0);
    float w = 1.0;
    for (int k = 0; k < INTERNAL; ++k) {
        acc += (w * (1.0 - F)) * env(refract(d, -n, 1.0 / e));
        w *= F;
        d -= 2.0 * c * n;  // reflected inside; the sphere's next hit: n' = n - 2 (n.d') d'
        n += 2.0 * c * d;
    }
    return acc + w * env(refract(d, -n, 1.0 / e));
#endif
}

vec3 refractedEnv(vec3 I, vec3 N, float e, vec3 R) {
    return throughMesh(vWorld, refract(I, N, e), e, R);
}
#else
vec3 refractedEnv(vec3 I, vec3 N, float e, vec3 R) {
    vec3 T = refract(I, N, e);
    return env(dot(T, T) == 0.0 ? R : T);
}
#endif

#ifdef SHADER_PBR
// env_lights.py: the environment's brightest regions as point lights (its excess over `threshold` x the
// mean luminance, clustered). They get the full view-dependent GGX BRDF (`envLights`); realtime reads the
// residual's own level as preLo (`residual_prefilter`; near a mirror: takes their share out of the chain's
// read, `envTakeOut`), accurate samples a residual chain.
uniform int numEnvLights;
uniform vec3 envLightDir[MAX_ENV_LIGHTS];
uniform vec3 envLightE[MAX_ENV_LIGHTS];  // energy: excess radiance x solid angle
uniform vec4 preKernel;                  // alpha and 1 / (4 W) of the levels preLo, preHi
uniform float envLightShare;             // realtime between the unfiltered level 0 and level 1: the blend
uniform bool envTakeOut;                 // realtime on the chain (not the residual's own level): take_out

float ggxD(float noh, float a2) {
    float d = noh * noh * (a2 - 1.0) + 1.0;
    return a2 / (3.14159265358979 * d * d);
}

// env_lights.py `direct` (f(v, l) (n.l) E summed over the lights) and, with `takeOut`, `take_out`: what the
// lights add to the prefiltered read along Rd (the prefilter's kernel, blended like preLo / preHi).
// Two loops, the take-out one empty unless `takeOut`: llvmpipe runs an `if` on masked lanes, so inside
// the one loop the kernel was evaluated for every light even where nothing is taken out (the residual's
// own level, realtime's usual path). Both bounded by the post-depth coverage (lights.glsl `shadedCount`).
vec3 envLights(vec3 N, vec3 V, vec3 Rd, vec3 f0, float nov, bool takeOut, inout vec3 pre) {
    float alpha = max(roughness * roughness, 1e-4);
    float a2 = alpha * alpha;
    float gv = sqrt(nov * nov * (1.0 - a2) + a2);
    float kLo = preKernel.x * preKernel.x, kHi = preKernel.z * preKernel.z;
    int n = shadedCount(numEnvLights);
    int nTake = takeOut ? n : 0;
    for (int k = 0; k < nTake; ++k) {
        vec3 L = envLightDir[k];
        float rol = dot(Rd, L);
        if (rol > 0.0) {
            float noh = dot(Rd, normalize(Rd + L));
            pre -= envLightE[k] * (rol * mix(ggxD(noh, kLo) * preKernel.y, ggxD(noh, kHi) * preKernel.w, preT));
        }
    }
    vec3 direct = vec3(0.0);
    for (int k = 0; k < n; ++k) {
        vec3 L = envLightDir[k];
        vec3 E = envLightE[k];
        float nol = dot(N, L);
        if (nol > 0.0) {
            vec3 h = normalize(V + L);
            float x = 1.0 - clamp(dot(V, h), 0.0, 1.0);
            float x2 = x * x;
            float vis = 0.5 / max(nol * gv + nov * sqrt(nol * nol * (1.0 - a2) + a2), 1e-30);
            direct += E * (f0 + (1.0 - f0) * (x2 * x2 * x)) * (ggxD(dot(N, h), a2) * vis * nol);
        }
    }
    return direct * envLightShare;
}
#endif

#ifdef SHADER_PBR
// material.py `horizon_lift`: a read direction under HORIZON_LIFT x alpha of elevation moved half way there
vec3 horizonLift(vec3 N, vec3 Rd, float a) {
    float hz = HORIZON_LIFT * a;
    float c = clamp(dot(N, Rd), -1.0, 1.0);
    float el = asin(c);
    vec3 T = Rd - N * c;
    float lt = length(T);
    if (el >= hz || lt < 1e-6) return Rd;
    float e = el + HORIZON_MIX * (hz - el);
    return cos(e) * (T / lt) + sin(e) * N;
}
#endif

#ifdef PBR_ACCURATE
// pbr `quality = accurate`: pbr_vndf.py `fis_specular`, sample for sample (visible-normal GGX samples in a
// frame whose tangent follows the view, the Hammersley set shifted per pixel, each light direction read
// from the environment's box mips (nearest level, bilinear) at the level whose texel covers the sample's
// share of the lobe, finer by LOD_BIAS; normalised by the samples' weights and scaled by the DFG table's energy).
uniform samplerCube envChain;
uniform float envLevels;
uniform float fisLod0;           // 0.5 log2(1 / (S Omega_p)) + LOD_BIAS
uniform vec4 fisU[FIS_SAMPLES];  // the Hammersley points (u1, cos 2 pi u2, sin 2 pi u2, 0)

uint wangHash(uint s) {
    s = (s ^ 61u) ^ (s >> 16);
    s *= 9u;
    s = s ^ (s >> 4);
    s *= 0x27d4eb2du;
    return s ^ (s >> 15);
}

// pbr_vndf.py `pixel_shift`: the pixel's Cranley-Patterson shift of the sample set
vec2 pixelShift() {
    uvec2 p = uvec2(gl_FragCoord.xy);
    uint h1 = wangHash(p.x * 1973u + p.y * 9277u + 26699u);
    uint h2 = wangHash(h1);
    return vec2(float(h1 >> 8u), float(h2 >> 8u)) * (1.0 / 16777216.0);
}

vec3 fisSpecular(vec3 N, vec3 V, vec3 f0, vec3 energy) {
    float alpha = max(roughness * roughness, 1e-4);
    float a2 = alpha * alpha;
    vec3 T = V - N * dot(N, V);
    float lt = length(T);
    if (lt > 1e-5) {
        T /= lt;
    } else {  // head-on: Duff et al.'s frame
        float sgn = N.z >= 0.0 ? 1.0 : -1.0;
        float a = -1.0 / (sgn + N.z);
        T = vec3(1.0 + sgn * N.x * N.x * a, sgn * N.x * N.y * a, -sgn * N.x);
    }
    vec3 Bt = cross(N, T);
    vec3 vl = normalize(vec3(dot(V, T), dot(V, Bt), max(dot(V, N), 1e-4)));
    float nov = vl.z;
    float lamV = 0.5 * (sqrt(1.0 + a2 * (1.0 - nov * nov) / (nov * nov)) - 1.0);
    // Heitz 2018's visible-normal warp: everything but the disk point is the pixel's
    vec3 vh = normalize(vec3(alpha * vl.x, alpha * vl.y, vl.z));
    float lensq = vh.x * vh.x + vh.y * vh.y;
    vec3 t1 = lensq > 1e-14 ? vec3(-vh.y, vh.x, 0.0) * inversesqrt(lensq) : vec3(1.0, 0.0, 0.0);
    vec3 t2 = cross(vh, t1);
    float sw = 0.5 * (1.0 + vh.z);
    vec2 shift = pixelShift();
    float cs = cos(6.28318530717958648 * shift.y), sn = sin(6.28318530717958648 * shift.y);
    float lod0 = fisLod0 + 0.5 * log2(3.14159265358979 * (1.0 + lamV) * 4.0 * nov / a2);
    vec3 acc = vec3(0.0), wsum = vec3(0.0);
    for (int k = 0; k < FIS_SAMPLES; ++k) {
        vec4 q = fisU[k];
        float r = sqrt(fract(q.x + shift.x));
        float p1 = r * (q.y * cs - q.z * sn);
        float p2 = (1.0 - sw) * sqrt(max(0.0, 1.0 - p1 * p1)) + sw * (r * (q.z * cs + q.y * sn));
        float p3 = sqrt(max(0.0, 1.0 - p1 * p1 - p2 * p2));
        vec3 nh = p1 * t1 + p2 * t2 + p3 * vh;
        vec3 h = normalize(vec3(alpha * nh.x, alpha * nh.y, max(nh.z, 1e-6)));
        float voh = dot(vl, h);
        vec3 l = 2.0 * voh * h - vl;
        if (l.z > 0.0) {
            float nol = max(l.z, 1e-6);
            float lamL = 0.5 * (sqrt(1.0 + a2 * (1.0 - nol * nol) / (nol * nol)) - 1.0);
            float g = (1.0 + lamV) / (1.0 + lamV + lamL);  // G2 / G1(v)
            float d = h.z * h.z * (a2 - 1.0) + 1.0;
            float lod = clamp(lod0 + log2(d), 0.0, envLevels - 1.0);  // fisLod0 - 0.5 log2(pdf)
            float x = 1.0 - clamp(voh, 0.0, 1.0);
            float x2 = x * x;
            vec3 w = g * (f0 + (1.0 - f0) * (x2 * x2 * x));
            acc += w * textureLod(envChain, l.x * T + l.y * Bt + l.z * N, lod).rgb;
            wsum += w;
        }
    }
    return energy * acc / max(wsum, vec3(1e-30));
}
#endif

vec3 irradiance(vec3 N, vec3 P) {
    vec3 shadowed, full;
    gatherShadowed(N, P, shadowed, full);
    if (useIrr) return max(texture(diffMap, N).rgb - full, vec3(0.0)) + shadowed;
    return gatherRest(N) + shadowed;
}

void main() {
    vec3 N = normalize(vNormal);
    if (!gl_FrontFacing) N = -N;
    vec3 I = normalize(vWorld - eye);
    float cosIn = clamp(-dot(I, N), 0.0, 1.0);
    vec3 R = reflect(I, N);
    vec3 c;
#if defined(SHADER_REFLECTION)
    c = env(R);
#elif defined(SHADER_DIFFUSE)
    c = albedo * irradiance(N, vWorld);
#elif defined(SHADER_REFLECT_DIFFUSE)
    c = mix(albedo * irradiance(N, vWorld), env(R), weight);
#elif defined(SHADER_REFRACTION)
    c = mix(refractedEnv(I, N, eta, R), env(R), fresnel(cosIn, eta));
#elif defined(SHADER_FRESNEL_DIFFUSE)
    c = mix(albedo * irradiance(N, vWorld), env(R), fresnel(cosIn, eta));
#elif defined(SHADER_CHROMATIC_DISPERSION)
    vec3 refl = env(R);
    c.r = mix(refractedEnv(I, N, etaRGB.r, R).r, refl.r, fresnel(cosIn, etaRGB.r));
    c.g = mix(refractedEnv(I, N, etaRGB.g, R).g, refl.g, fresnel(cosIn, etaRGB.g));
    c.b = mix(refractedEnv(I, N, etaRGB.b, R).b, refl.b, fresnel(cosIn, etaRGB.b));
#elif defined(SHADER_PBR)
    float ndv = max(cosIn, 1e-4);
    vec3 f0 = mix(vec3(0.04), albedo, metallic);
    vec3 fr = f0 + (max(vec3(1.0 - roughness), f0) - f0) * pow(1.0 - ndv, 5.0);
    vec3 kd = (1.0 - fr) * (1.0 - metallic);
    vec2 ab = texture(brdfLut, vec2(ndv, roughness)).rg;
#ifdef PBR_ACCURATE
    vec3 unused = vec3(0.0);
    vec3 direct = envLights(N, -I, N, f0, ndv, false, unused);
    c = kd * albedo * irradiance(N, vWorld) + fisSpecular(N, -I, f0, f0 * ab.x + ab.y) + direct;
#else
    // material.py `dominant_direction`: R pulled toward N (Frostbite's fit, alpha = roughness^2)
    float a = roughness * roughness;
    float lerpF = (1.0 - a) * (sqrt(1.0 - a) + a);
    vec3 Rd = horizonLift(N, normalize(mix(N, R, lerpF)), a);
    vec3 pre = mix(texture(preLo, Rd).rgb, texture(preHi, Rd).rgb, preT);
    vec3 direct = envLights(N, -I, Rd, f0, ndv, envTakeOut, pre);
    c = kd * albedo * irradiance(N, vWorld) + max(pre, vec3(0.0)) * (f0 * ab.x + ab.y) + direct;
#endif
#elif defined(SHADER_LIT)
    vec3 ks = mix(vec3(0.04), albedo, metallic);
    float norm = (blinnExponent + 8.0) / (8.0 * 3.14159265358979);
    // Lambert split and Blinn-Phong share each shadowed light's visibility; the unshadowed lights
    // get their own loop (no shadow lookup) and their Lambert sum only without an irradiance cube.
    vec3 spec = vec3(0.0), shadowed = vec3(0.0), full = vec3(0.0), rest = vec3(0.0);
    int nS = shadedCount(numShadowed), nL = shadedCount(numLights);
    for (int k = 0; k < nS; ++k) {
        vec3 L = lightDir[k].xyz;
        float ndl = max(dot(N, L), 0.0);
        float v = lightVisibility(k, vWorld, N);
        vec3 d = lightColor[k].rgb * (ndl * INV_PI);
        full += d;
        shadowed += d * v;
        spec += lightColor[k].rgb * (v * ndl * blinn(N, L, I));
    }
    for (int k = numShadowed; k < nL; ++k) {
        vec3 L = lightDir[k].xyz;
        float ndl = max(dot(N, L), 0.0);
        vec3 c = lightColor[k].rgb * ndl;
        rest += c;
        spec += c * blinn(N, L, I);
    }
    vec3 e = useIrr ? max(texture(diffMap, N).rgb - full, vec3(0.0)) + shadowed : rest * INV_PI + shadowed;
    c = albedo * (1.0 - metallic) * e + ks * (norm * spec);
#else
#error "object.frag needs a SHADER_* define"
#endif
    fragColor = vec4(c, 1.0);
}
