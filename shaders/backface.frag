// Back faces (drawn with front faces culled) or front faces (back culled) of a closed refracting mesh,
// nearest kept: world position
// (w = 1 where covered) and outward normal per pixel, read by object.frag's two-interface refraction.
in vec3 vWorld;
in vec3 vNormal;
layout(location = 0) out vec4 backPos;
layout(location = 1) out vec4 backNrm;
void main() {
    backPos = vec4(vWorld, 1.0);
    backNrm = vec4(normalize(vNormal), 1.0);
}
