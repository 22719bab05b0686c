// Writes the interpolated linear view depth (camera-space -z) of the nearest surface.
in float viewDepth;
out float depth;
void main() { depth = viewDepth; }
