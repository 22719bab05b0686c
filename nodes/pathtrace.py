"""PathTrace: the scene RenderToFBO rasterises, path traced by Mitsuba 3 (the ground truth to compare with)."""

from __future__ import annotations

from nodeibl.algo import pathtrace as pt
from nodeibl.algo import render_gl
from nodeibl.algo.camera import OrbitCamera
from nodeibl.datatypes import Image
from nodeibl.errors import InputError
from nodeibl.nodes.render import ORBIT_CAMERA
from nodeibl.params import Bool, Enum, Int
from nodeibl.registry import Input, NodeType, Output, register


@register
class PathTrace(NodeType):
    type_name = "PathTrace"
    version = 2  # 2: the environment on a 16x (was 8x) envmap grid (mirror 2.9 -> 1.9 % RMS on uffizi)
    category = "Render"
    doc = ("Path-trace the objects RenderToFBO draws (same meshes, camera, environment, ground catcher) with "
           "Mitsuba 3 (pip install 'nodeibl[reference]'): the ground truth a Compare node measures the "
           "real-time shaders against. Pixel-area averages (box filter), linear HDR, alpha = coverage. "
           "Shader mapping: reflection -> perfect mirror conductor (exact); diffuse -> Lambertian (exact); "
           "reflect_diffuse -> blend of the two by `weight` (exact); refraction -> smooth dielectric, "
           "int_ior = 1/eta, both interfaces and every internal bounce (exact; `fresnel = empirical` is "
           "replaced by the exact Fresnel term); chromatic_dispersion -> the same, rendered once per "
           "channel with eta_rgb; fresnel_diffuse -> smooth plastic (Lambert base under a dielectric coat, "
           "approximation: the coat's internal reflections differ from mix(diffuse, mirror, F)); pbr -> "
           "GGX rough conductor (metallic, F = albedo, approximation: no Schlick rise at grazing for "
           "coloured metals; Mitsuba's Smith G is the separable G1(v) G1(l), the shader's the height-correlated "
           "one, which reflects up to 1 % more at roughness 0.3 and 4-7 % more at 0.6 for n.v 0.2-0.1, about "
           "1-3 % of a metal sphere's light at 0.6) blended with GGX rough plastic (dielectric, IOR 1.5), "
           "alpha = roughness^2 as in the shader; lit -> the same as pbr lit by the environment "
           "(approximation: the real-time `lit` sees only the median-cut lights). The environment is the "
           "`environment` cube, else the background, else the first object's specular cube; the lights "
           "input is not needed (the environment itself is sampled).")
    inputs = (
        Input("objects", "object", "things to trace (as connected to RenderToFBO)", optional=True, multi=True),
        Input("background", "cube", "environment drawn behind everything (and lighting, without `environment`)",
              optional=True),
        Input("environment", "cube", "environment that lights the scene (default: the background)", optional=True),
    )
    outputs = (Output("image", "image", "linear HDR RGBA, row 0 at the top"),)
    params = (
        Int("width", 256, "image width in pixels", min=1, max=8192, soft_max=1024),
        Int("height", 256, "image height in pixels", min=1, max=8192, soft_max=1024),
        *ORBIT_CAMERA,  # the same camera as RenderToFBO
        Bool("ground", False, "shadow-catching plane under the objects: background times the traced shadow ratio"),
        Int("spp", 64, "samples per pixel (noise falls as 1/sqrt(spp))", min=1, max=1 << 20, soft_max=4096),
        Int("max_depth", 8, "longest path (bounces + 1); glass needs several", min=1, max=64),
        Int("seed", 0, "random seed (a different seed gives independent noise)", min=0, max=1 << 30),
        Enum("variant", "scalar_rgb", pt.VARIANTS,
             "Mitsuba variant: scalar_rgb runs everywhere; llvm_ad_rgb is vectorised (needs libLLVM >= 16)"),
    )

    def compute(self, ctx, inputs, params):
        if not pt.available():
            raise InputError(pt.INSTALL_HINT)
        objects = [o for o in inputs["objects"] if o is not None]
        for k, o in enumerate(objects):
            render_gl.validate_object(o, f"objects[{k}]")
        env = inputs["environment"] if inputs["environment"] is not None else inputs["background"]
        if env is None:
            env = next((o.specular for o in objects if o.specular is not None), None)
            if env is None:
                ctx.warn("environment: nothing lights the scene (connect a background or environment cube)")
        camera = OrbitCamera(params["yaw"], params["pitch"], params["distance"], params["fov"],
                             tuple(params["target"]))
        settings = pt.TraceSettings(width=params["width"], height=params["height"], camera=camera,
                                    spp=params["spp"], max_depth=params["max_depth"], seed=params["seed"],
                                    ground=params["ground"], variant=params["variant"])
        if params["ground"] and not objects:
            ctx.warn("ground: no objects, so nothing casts a shadow on it")
        for o in objects:
            if o.shader in ("fresnel_diffuse", "pbr", "lit") or (
                    o.shader in ("refraction", "chromatic_dispersion") and o.material.get("fresnel") == "empirical"):
                ctx.warn(f"{o.shader}: the path-traced material is an approximation of the shader (see the doc)")
                break
        ctx.progress(0.0, "path tracing")
        pixels, stats = pt.path_trace(objects, inputs["background"], env, settings,
                                      progress=lambda f: ctx.progress(f, "path tracing"))
        ctx.stats.update(stats)
        if stats.get("non_finite_pixels"):
            ctx.warn(f"{stats['non_finite_pixels']} pixels came back non-finite and were set to 0")
        meta = {"camera": {"yaw": camera.yaw, "pitch": camera.pitch, "distance": camera.distance,
                           "fov": camera.fov, "target": list(camera.target)},
                "spp": params["spp"]}
        return {"image": Image(pixels, meta)}
