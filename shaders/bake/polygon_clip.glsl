// A convex polygon clipper for the passes that cut triangles by cells and planes
// (solid_angle_seeds.comp; aogpu.reference.propagate.clip_by mirrors it): Sutherland-Hodgman,
// one axis-aligned plane at a time, on a polygon of up to 9 corners held in registers. A
// triangle cut by the faces of one box keeps at most 9 corners (3 + one per face), and so does
// every intermediate step, each the triangle cut by a box.

// The clipper's polygon: up to 9 corners (a triangle cut by a cell's 6 faces) in named
// registers, not an array. llvmpipe keeps an array that each lane indexes in scratch memory,
// one access per lane, where the clipper spent most of its time; here each corner is written
// by a select on its slot, the same values in vector registers.
struct Polygon {
    vec3 v0, v1, v2, v3, v4, v5, v6, v7, v8;
    int count;
};

// Corner x appended to o where ok (at most 9 corners, as the array clipper's bound).
void append(inout Polygon o, vec3 x, bool ok)
{
    ok = ok && o.count < 9;
    o.v0 = ok && o.count == 0 ? x : o.v0;
    o.v1 = ok && o.count == 1 ? x : o.v1;
    o.v2 = ok && o.count == 2 ? x : o.v2;
    o.v3 = ok && o.count == 3 ? x : o.v3;
    o.v4 = ok && o.count == 4 ? x : o.v4;
    o.v5 = ok && o.count == 5 ? x : o.v5;
    o.v6 = ok && o.count == 6 ? x : o.v6;
    o.v7 = ok && o.count == 7 ? x : o.v7;
    o.v8 = ok && o.count == 8 ? x : o.v8;
    o.count += ok ? 1 : 0;
}

// Whether a corner d = (x[ax] - bound) * sgn from a plane is on the cell's side of it: cells
// are half-open, [k, k + 1), so a polygon lying in the plane between two cells is the upper
// one's alone (both would count its area, the inclusive test's double count); the grid's
// last cell also keeps its top face (`closed`).
bool insidePlane(float d, bool closed)
{
    return closed ? d >= 0.0 : d > 0.0;
}

// Sutherland-Hodgman's step for the edge from corner i (p) to the next (q; the first after
// the last): p if it is inside, and the crossing if the edge crosses the plane.
void clipEdge(inout Polygon o, Polygon s, int i, vec3 p, vec3 next, int ax, float bound, float sgn, bool closed)
{
    bool corner = i < s.count;
    vec3 q = i + 1 < s.count ? next : s.v0;
    float dp = (p[ax] - bound) * sgn;
    float dq = (q[ax] - bound) * sgn;
    bool inP = insidePlane(dp, closed), inQ = insidePlane(dq, closed);
    append(o, p, corner && inP);
    append(o, p + (dp / (dp - dq)) * (q - p), corner && inP != inQ);
}

// s clipped to the side of the plane (axis ax, at bound) where (x[ax] - bound) * sgn is
// inside (insidePlane).
Polygon clipped(Polygon s, int ax, float bound, float sgn, bool closed)
{
    Polygon o = Polygon(vec3(0.0), vec3(0.0), vec3(0.0), vec3(0.0), vec3(0.0), vec3(0.0), vec3(0.0), vec3(0.0),
                        vec3(0.0), 0);
    clipEdge(o, s, 0, s.v0, s.v1, ax, bound, sgn, closed);
    clipEdge(o, s, 1, s.v1, s.v2, ax, bound, sgn, closed);
    clipEdge(o, s, 2, s.v2, s.v3, ax, bound, sgn, closed);
    clipEdge(o, s, 3, s.v3, s.v4, ax, bound, sgn, closed);
    clipEdge(o, s, 4, s.v4, s.v5, ax, bound, sgn, closed);
    clipEdge(o, s, 5, s.v5, s.v6, ax, bound, sgn, closed);
    clipEdge(o, s, 6, s.v6, s.v7, ax, bound, sgn, closed);
    clipEdge(o, s, 7, s.v7, s.v8, ax, bound, sgn, closed);
    clipEdge(o, s, 8, s.v8, s.v0, ax, bound, sgn, closed);
    return o;
}

