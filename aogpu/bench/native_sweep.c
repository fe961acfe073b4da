/* The sweep recurrence written plainly in C, one thread: the native baseline that
 * `aogpu bench speed` compares the GPU sweep with. Same layout as aogpu: seeds and swept
 * values are [o][z][y][x] float32; octant o's sign on axis a is +1 when bit a of o is set;
 * combine (a + b + c - abc) / 3; neighbours outside the grid are 0. */
void aogpu_native_sweep(const float *seeds, float *out, int nx, int ny, int nz)
{
    long n = (long)nx * ny * nz;
    for (int o = 0; o < 8; ++o) {
        int sx = (o & 1) ? 1 : -1, sy = (o & 2) ? 1 : -1, sz = (o & 4) ? 1 : -1;
        const float *w = seeds + o * n;
        float *v = out + o * n;
        for (int zf = 0; zf < nz; ++zf) {
            int z = sz > 0 ? zf : nz - 1 - zf;
            for (int yf = 0; yf < ny; ++yf) {
                int y = sy > 0 ? yf : ny - 1 - yf;
                const float *up_y = yf > 0 ? v + ((long)z * ny + (y - sy)) * nx : 0;
                const float *up_z = zf > 0 ? v + ((long)(z - sz) * ny + y) * nx : 0;
                float *row = v + ((long)z * ny + y) * nx;
                const float *wrow = w + ((long)z * ny + y) * nx;
                float prev = 0.0f;
                for (int xf = 0; xf < nx; ++xf) {
                    int x = sx > 0 ? xf : nx - 1 - xf;
                    float b = up_y ? up_y[x] : 0.0f;
                    float c = up_z ? up_z[x] : 0.0f;
                    float s = wrow[x];
                    prev = s + (1.0f - s) * (prev + b + c - prev * b * c) * (1.0f / 3.0f);
                    row[x] = prev;
                }
            }
        }
    }
}
