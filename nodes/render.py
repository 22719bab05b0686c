"""MaterialShader (mesh + material -> drawable object) and RenderToFBO (objects -> float HDR image).

The shading model is written once in `nodeibl/algo/material.py`; the GL renderer is
`nodeibl/algo/render_gl.py` and its numpy oracle `nodeibl/algo/render_ref.py`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from nodeibl.algo import env_lights, interreflect, render_gl
from nodeibl.algo import material as mat
from nodeibl.algo.camera import OrbitCamera
from nodeibl.algo.depth_gl import render_depth
from nodeibl.datatypes import Image, Lights, Object
from nodeibl.errors import InputError
from nodeibl.params import Bool, Color, Enum, Float, Int, Vec3
from nodeibl.registry import Input, NodeType, Output, register

SAMPLES = (0, 1, 2, 4, 8)


def _required_maps(shader: str) -> list[str]:
    return list(mat.NEEDS[shader])


@register
class MaterialShader(NodeType):
    type_name = "MaterialShader"
    version = 4  # 2: `interfaces` (two-interface refraction on closed meshes by default); 3: accurate_samples;
    # 4: pbr env_lights (64 by default), accurate takes 64 visible-normal samples
    category = "Render"
    doc = ("A mesh with one of the seed's IBL shaders (reflection, diffuse, reflect_diffuse, refraction, "
           "fresnel_diffuse, chromatic_dispersion) or pbr (GGX split sum) / lit (Lambert + Blinn-Phong "
           "from median-cut lights). Diffuse lookups use world-space normals.")
    inputs = (
        Input("mesh", "mesh", "the geometry (world space)"),
        Input("specular", "cube", "environment seen in reflections and refractions", optional=True),
        Input("diffuse", "cube", "irradiance cube (E/pi units, e.g. from DiffuseConvolve)", optional=True),
        Input("prefiltered", "cube", "GGX prefiltered chain with per-level roughness (pbr)", optional=True),
        Input("lights", "lights", "median-cut lights for `lit` (the render's lights take precedence)",
              optional=True),
    )
    outputs = (Output("object", "object", "mesh + material, drawn by RenderToFBO"),)
    params = (
        Enum("shader", "reflection", mat.SHADERS, "which shading model (seed report 4.5.1, plus pbr and lit)"),
        Color("albedo", mat.DEFAULTS["albedo"], "diffuse colour (pbr/lit: base colour)"),
        Float("weight", mat.DEFAULTS["weight"], "reflect_diffuse: share of the mirror term", min=0.0, max=1.0),
        Float("fresnel_scale", mat.DEFAULTS["fresnel_scale"],
              "seed eq. 7 scale; bias = 1 - scale is the reflection seen head-on", min=0.0, max=1.0),
        Float("fresnel_power", mat.DEFAULTS["fresnel_power"], "seed eq. 7 exponent", min=0.0, max=64.0,
              soft_max=10.0),
        Enum("fresnel", mat.DEFAULTS["fresnel"], mat.FRESNEL_MODES,
             "empirical: seed eq. 7; dielectric: exact Fresnel reflectance from eta"),
        Float("eta", mat.DEFAULTS["eta"], "index ratio n_outside / n_inside for refract()", min=0.01, max=4.0,
              soft_min=0.3, soft_max=1.5),
        Vec3("eta_rgb", mat.DEFAULTS["eta_rgb"], "chromatic_dispersion: eta per channel", min=0.01, max=4.0,
             soft_min=0.3, soft_max=1.5),
        Float("roughness", mat.DEFAULTS["roughness"], "pbr/lit: perceptual roughness (GGX alpha = r^2)",
              min=0.0, max=1.0),
        Float("metallic", mat.DEFAULTS["metallic"], "pbr/lit: 0 dielectric, 1 metal", min=0.0, max=1.0),
        Enum("interfaces", mat.DEFAULTS["interfaces"], mat.INTERFACES,
             "refraction/chromatic_dispersion on a closed mesh: two = the ray enters and leaves (back-face "
             "position and normal per pixel, Fresnel at both, then the light reflected inside: on a sphere 3 "
             "more hits of the sphere itself, exact; on any other mesh up to 4 more hits found by marching "
             "against the nearest front and back faces, exact for convex meshes (cube, polyhedra) up to the "
             "march, which picks the wrong face next to edges; light still inside after them, past the "
             "critical angle, shows the environment's mean). Non-convex meshes (torus, teapot-like shapes): "
             "only the nearest front and back faces are known, so a ray that would leave and re-enter "
             "stops at the first exit (luminance within ~15 % of the path tracer's, details off); one = "
             "the seed's single refraction. Open meshes always use one"),
        Enum("quality", mat.DEFAULTS["quality"], mat.QUALITIES,
             "pbr: realtime = split sum (prefiltered chain + DFG table) with the env lights; accurate = "
             "per-pixel filtered importance sampling of the environment's mips (`accurate_samples` "
             "visible-normal GGX samples, the Fresnel and visibility of each; no N = V = R assumption) with "
             "the env lights"),
        Int("accurate_samples", mat.FIS_SAMPLES, "pbr accurate: visible-normal GGX samples a pixel (each pixel "
            "shifts the set, so supersampling averages them); the frame time grows with it",
            min=1, max=mat.MAX_FIS_SAMPLES, soft_max=512),
        Int("env_lights", mat.DEFAULTS["env_lights"], "pbr: the environment's brightest regions (its excess "
            "over 0.35 x the mean luminance, clustered within 8 degrees, for realtime; over the mean, within 4, "
            "for accurate) become up to this many point lights shaded with the full, view-dependent GGX BRDF; "
            "realtime reads the rest from its own GGX level at the roughness (computed when the roughness or "
            "environment changes), accurate samples the rest; they fade out toward a mirror (realtime under "
            "the first prefiltered level's roughness, where their share is taken out of the chain's read, "
            "accurate under 0.2). Fewer is faster (realtime ennis metal: 40 lights 14 % RMS against the path "
            "tracer, 64: 12 %). 0: off (the plain split sum / sampling)", min=0,
            max=env_lights.MAX_LIGHTS),
    )

    def check(self, params: dict[str, Any], connected: set[str]) -> list[str]:
        shader = params.get("shader", "reflection")
        problems = [f"{name}: shader '{shader}' needs the '{name}' cube input"
                    for name in _required_maps(shader) if name not in connected]
        if shader == "pbr" and not {"prefiltered", "specular"} & connected:
            problems.append("prefiltered: shader 'pbr' needs a 'prefiltered' (or 'specular') cube input")
        return problems

    def compute(self, ctx, inputs, params):
        shader = params["shader"]
        mesh = inputs["mesh"]
        if mesh is None:
            raise InputError("mesh: no mesh connected")
        for name in _required_maps(shader):
            if inputs[name] is None:
                raise InputError(f"{name}: shader '{shader}' needs the '{name}' cube input")
        if shader == "pbr" and inputs["prefiltered"] is None and inputs["specular"] is None:
            raise InputError("prefiltered: shader 'pbr' needs a 'prefiltered' (or 'specular') cube input")
        material = {k: params[k] for k in mat.DEFAULTS}
        obj = Object(mesh=mesh, shader=shader, material=material, specular=inputs["specular"],
                     diffuse=inputs["diffuse"], prefiltered=inputs["prefiltered"], lights=inputs["lights"])
        render_gl.validate_object(obj, "mesh")
        if shader == "pbr" and inputs["prefiltered"] is None:
            ctx.warn("pbr without a prefiltered chain: the specular cube's levels stand in for it")
        ctx.stats["triangles"] = int(len(mesh.indices))
        return {"object": obj}


def _scene_lights(ctx, objects: list[Object], lights: Lights | None) -> Lights | None:
    """The render's lights, else those an object brought (for `lit`): they get the shadow maps."""
    if lights is not None:
        return lights
    carried = [o.lights for o in objects if o.lights is not None]
    if not carried:
        return None
    first = carried[0]
    if any(not (np.array_equal(c.directions, first.directions) and np.array_equal(c.colors, first.colors))
           for c in carried[1:]):
        ctx.warn("objects bring different light sets: the first one lights the whole scene")
    return first


#: The orbit camera's params (algo/camera.OrbitCamera), shared by every node that renders the scene
#: (RenderToFBO, PathTrace) so the same values give the same view.
ORBIT_CAMERA = (
    Float("yaw", 0.0, "camera orbit angle about +Y, degrees (0: camera on +Z)", soft_min=-180, soft_max=180),
    Float("pitch", 15.0, "camera elevation, degrees", min=-89.9, max=89.9),
    Float("distance", 3.5, "camera distance from the target", min=1e-3, soft_max=20.0),
    Float("fov", 45.0, "vertical field of view, degrees", min=1.0, max=170.0),
    Vec3("target", (0.0, 0.0, 0.0), "point the camera orbits and looks at", soft_min=-5.0, soft_max=5.0),
)


@register
class RenderToFBO(NodeType):
    type_name = "RenderToFBO"
    version = 12  # 2: `depth` output + interreflection switch; 3: two-interface refraction, shadow_rest = nearest;
    # 4: pbr realtime reads the chain along the dominant direction, accurate takes 256 samples;
    # 5: shadow_rest = cluster by default (soft contact shadows where `nearest` drew a black disc);
    # 6: two-interface glass follows 3 internal bounces past the exit (was: one, leaving along R2);
    # 7: pbr env lights, accurate pbr's visible-normal sampling (issue 13);
    # 8: on meshes but spheres the glass bounces are found through the mesh (front- and back-face march), trapped
    # light shows the environment's mean (was: the sphere fit, and env(R2) past the critical angle);
    # 9: realtime pbr lifts its read direction off the horizon (material.py `horizon_lift`)
    # 10: glass's trapped light shows the cube's exact solid-angle mean (was a 4096-direction estimate:
    # 41 % off on grace, whose sun few directions hit); 11: the ground's shadow ratio clamped at 1 and pbr's
    # split-sum table from the GPU pass (float noise, <= 1e-4); 12: realtime pbr's residual level at most 16 / r
    # texels a face (`env_lights.residual_size`: on a 256^2 chain r 0.3 64^2, was 128^2; a 128^2 chain unchanged)
    category = "Render"
    uses_gl = True
    doc = ("Render objects over the background cube (skybox) into a float framebuffer (MSAA resolved): "
           "linear HDR, alpha = coverage. With lights, the strongest `shadow_lights` cast shadow maps "
           "onto the objects and the optional shadow-catching ground. Glass (`interfaces = two`) is exact "
           "for spheres and convex meshes (up to the exit march); non-convex meshes are approximate "
           "(see MaterialShader `interfaces`).")
    inputs = (
        Input("objects", "object", "things to draw (none: background only)", optional=True, multi=True),
        Input("background", "cube", "environment drawn behind everything", optional=True),
        Input("lights", "lights", "median-cut lights: shadows and `lit` shading", optional=True),
    )
    outputs = (Output("image", "image", "linear HDR RGBA, row 0 at the top"),
               Output("depth", "image", "linear view depth (distance along the view axis, scene units) at "
                      "each pixel centre; +inf where only the background shows (for DepthOfField)"))
    params = (
        Int("width", 512, "image width in pixels", min=1, max=8192, soft_max=2048),
        Int("height", 512, "image height in pixels", min=1, max=8192, soft_max=2048),
        Int("samples", 4, "MSAA samples per pixel: 0 (off), 1, 2, 4 or 8 (capped by the driver)", min=0, max=8),
        Enum("format", "rgba16f", tuple(render_gl.FORMATS), "framebuffer precision"),
        *ORBIT_CAMERA,
        Bool("ground", False, "shadow-catching plane under the objects (shows the background, darkened)"),
        Int("shadow_lights", 16, "the strongest K lights cast shadow maps (the rest: shadow_rest)",
            min=0, max=256, soft_max=64),
        Int("shadow_size", 512, "shadow map size per light (pixels of its atlas tile)", min=16, max=4096),
        Float("shadow_bias", 0.002, "depth bias against shadow acne (fraction of the scene depth)",
              min=0.0, max=0.1),
        Bool("interreflection", False, "objects see each other (one bounce): each reflective object's "
             "environment becomes a cube rendered from its centre with the other objects in it"),
        Int("interreflection_size", 128, "face size of those cubes", min=8, max=1024, soft_max=512),
        Enum("shadow_rest", "cluster", mat.SHADOW_REST,
             "all the lights' energy in the shadow_lights shadow maps: cluster = the lights merged into that "
             "many energy-weighted clusters, each shadowed from its mean direction (soft contact shadows; "
             "darkening as a path tracer's); nearest = the strongest lights stay, each other one takes the "
             "shadow of its nearest (right in total, but a black disc under objects); unshadowed = the rest "
             "light the shadows too (before version 2)"),
    )

    def check(self, params: dict[str, Any], connected: set[str]) -> list[str]:
        if params.get("samples", 4) not in SAMPLES:
            return [f"samples: must be one of {', '.join(map(str, SAMPLES))}"]
        return []

    @staticmethod
    def peak_bytes(params: dict[str, Any], inputs: dict[str, Any]) -> int:
        """Framebuffers (multisampled colour + depth, the resolve target), the float32 read-back and
        its flipped copy, and the shadow atlas (GL memory is host memory with llvmpipe)."""
        import math

        w, h, n = params["width"], params["height"], max(1, params["samples"])
        texel = 16 if params["format"] == "rgba32f" else 8
        frame = w * h * (n * (texel + 4) + texel + 2 * 16)
        objects = [o for o in inputs.get("objects") or [] if o is not None]
        lights = inputs.get("lights") or next((o.lights for o in objects if o.lights is not None), None)
        k = min(params["shadow_lights"], len(lights.directions), 256) if lights is not None and objects else 0
        atlas = (math.ceil(math.sqrt(k)) * params["shadow_size"]) ** 2 * 4 if k else 0
        return frame + atlas

    def compute(self, ctx, inputs, params):
        if params["samples"] not in SAMPLES:
            raise InputError(f"samples: must be one of {', '.join(map(str, SAMPLES))}, got {params['samples']}")
        objects = [o for o in inputs["objects"] if o is not None]
        lights = _scene_lights(ctx, objects, inputs["lights"])
        if params.get("interreflection"):
            ctx.progress(0.0, "rendering interreflection cubes")
            objects, captured = interreflect.with_interreflections(
                objects, inputs["background"], lights, params["interreflection_size"], params["format"],
                params["shadow_lights"])
            ctx.stats["interreflection_cubes"] = captured
        if params["ground"] and lights is None:
            ctx.warn("ground: no lights connected, so nothing casts a shadow on it")
        camera = OrbitCamera(params["yaw"], params["pitch"], params["distance"], params["fov"],
                             tuple(params["target"]))
        settings = render_gl.RenderSettings(
            width=params["width"], height=params["height"], samples=params["samples"],
            format=params["format"], camera=camera, ground=params["ground"],
            shadow_lights=params["shadow_lights"], shadow_size=params["shadow_size"],
            shadow_bias=params["shadow_bias"], shadow_rest=params["shadow_rest"])
        ctx.progress(0.0, "uploading scene")
        with render_gl.SceneRenderer(objects, inputs["background"], lights, settings) as renderer:
            if params["samples"] > 1 and renderer.samples < params["samples"]:
                ctx.warn(f"samples: the driver allows at most {renderer.max_samples}; "
                         f"rendered with {renderer.samples}")
            if renderer.dropped_lights and any(o.shader == "lit" for o in objects):
                ctx.warn(f"lights: `lit` loops over the strongest {render_gl.MAX_LIGHTS}; the weakest "
                         f"{renderer.dropped_lights} only reach it through the irradiance cube")
            ctx.progress(0.3, "rendering")
            pixels = renderer.render()
            depth = render_depth(renderer, camera)
            ctx.stats["samples"] = renderer.samples
            ctx.stats["shadowed_lights"] = renderer.num_shadowed
            ctx.stats["lights"] = len(renderer.light_dirs)
        ctx.stats["objects"] = len(objects)
        ctx.stats["triangles"] = int(sum(len(o.mesh.indices) for o in objects))
        meta = {"camera": {"yaw": camera.yaw, "pitch": camera.pitch, "distance": camera.distance,
                           "fov": camera.fov, "target": list(camera.target)},
                "format": params["format"]}
        depth_meta = {"camera": meta["camera"], "kind": "depth", "units": "scene"}
        return {"image": Image(pixels, meta), "depth": Image(depth[:, :, None], depth_meta)}
