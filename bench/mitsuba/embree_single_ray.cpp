/* Embree's single-ray queries, called from a C++ loop: the rate issue 12's traversal goal names.

   Built and driven by traversal_bench.py (never by cargo): it compiles this file against the
   Embree 3 that Mitsuba 3's wheel ships (its headers in mitsuba/include/embree3, its
   libembree3.so beside the Python modules), the very library `scalar_rgb` calls one ray at a
   time. The scene is made the way Mitsuba makes it (src/render/scene_embree.inl: build quality
   HIGH, scene flags NONE; one triangle geometry per mesh) from the same triangles, and every
   ray is traced the way Mitsuba's scalar `ray_intersect_preliminary` and `ray_test` trace it
   (tnear 0, tfar the ray's t_max, a fresh intersect context per query). What is left out is
   Python: traversal_bench.py's scalar_rgb figures pay a Python loop step and call per ray.

   Usage: embree_single_ray TRIANGLES RAYS HITS
     TRIANGLES  float32 little-endian, 9 per triangle (three xyz corners)
     RAYS       float32, 8 per ray: origin xyz, direction xyz, t_max, kind (0 closest, 1 shadow)
     HITS       written once, before the first timed run: float32 per ray, the closest hit's t
                (inf: miss) or, for a shadow ray, 0 when occluded and inf when not; then uint32
                per ray, the closest hit's triangle (0xffffffff: none or shadow ray)
   Then for each line "run" on stdin it traces every closest-hit ray once and every shadow ray
   once and prints one JSON line: {"closest": {"rays", "per_s", "per_cpu_s"}, "shadow": ...},
   rays per wall second and per CPU second of this (only) thread. */

#include <embree3/rtcore.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

// Mitsuba builds Embree with its API in a C++ namespace (EMBREE_API_NAMESPACE: `mitsuba`), so
// this harness is C++ and brings the namespace in; the calls are Embree's C API as documented.
RTC_NAMESPACE_USE

static void *read_all(const char *path, size_t *bytes) {
    FILE *f = fopen(path, "rb");
    if (!f) {
        fprintf(stderr, "embree_single_ray: cannot open %s\n", path);
        exit(1);
    }
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    void *data = malloc(n > 0 ? (size_t)n : 1);
    if (!data || fread(data, 1, (size_t)n, f) != (size_t)n) {
        fprintf(stderr, "embree_single_ray: cannot read %s\n", path);
        exit(1);
    }
    fclose(f);
    *bytes = (size_t)n;
    return data;
}

static double seconds(clockid_t clock) {
    struct timespec ts;
    clock_gettime(clock, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static void on_error(void *user, enum RTCError code, const char *message) {
    (void)user;
    fprintf(stderr, "embree_single_ray: Embree error %d: %s\n", (int)code, message);
    exit(1);
}

static RTCScene make_scene(RTCDevice device, const float *tris, size_t count) {
    RTCScene scene = rtcNewScene(device);
    rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_HIGH);
    rtcSetSceneFlags(scene, RTC_SCENE_FLAG_NONE);
    RTCGeometry mesh = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    /* Embree's own buffers: it pads the vertex buffer for its 16-byte loads. */
    float *vertices = (float *)rtcSetNewGeometryBuffer(mesh, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                              3 * sizeof(float), 3 * count);
    unsigned *indices = (unsigned *)rtcSetNewGeometryBuffer(mesh, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                3 * sizeof(unsigned), count);
    memcpy(vertices, tris, 9 * count * sizeof(float));
    for (size_t i = 0; i < 3 * count; ++i)
        indices[i] = (unsigned)i; /* unshared corners, as the PLY Mitsuba loads */
    rtcCommitGeometry(mesh);
    rtcAttachGeometry(scene, mesh);
    rtcReleaseGeometry(mesh);
    rtcCommitScene(scene);
    return scene;
}

static void set_ray(struct RTCRay *ray, const float *r) {
    ray->org_x = r[0];
    ray->org_y = r[1];
    ray->org_z = r[2];
    ray->tnear = 0.0f;
    ray->dir_x = r[3];
    ray->dir_y = r[4];
    ray->dir_z = r[5];
    ray->time = 0.0f;
    ray->tfar = r[6];
    ray->mask = 0xffffffffu;
    ray->id = 0;
    ray->flags = 0;
}

/* Closest hit of ray r: t (inf: miss) and the triangle. */
static float closest(RTCScene scene, const float *r, unsigned *triangle) {
    struct RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    struct RTCRayHit rh;
    set_ray(&rh.ray, r);
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(scene, &context, &rh);
    *triangle = rh.hit.primID;
    return rh.hit.geomID == RTC_INVALID_GEOMETRY_ID ? INFINITY : rh.ray.tfar;
}

/* 1 when something blocks ray r before its t_max (Embree sets tfar to -inf then). */
static int occluded(RTCScene scene, const float *r) {
    struct RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    struct RTCRay ray;
    set_ray(&ray, r);
    rtcOccluded1(scene, &context, &ray);
    return ray.tfar < 0.0f;
}

int main(int argc, char **argv) {
    if (argc != 4) {
        fprintf(stderr, "usage: embree_single_ray TRIANGLES RAYS HITS\n");
        return 2;
    }
    size_t tri_bytes, ray_bytes;
    float *tris = (float *)read_all(argv[1], &tri_bytes);
    float *rays = (float *)read_all(argv[2], &ray_bytes);
    size_t tri_count = tri_bytes / (9 * sizeof(float));
    size_t ray_count = ray_bytes / (8 * sizeof(float));

    /* One build thread and no worker threads left waiting: the queries run on this thread. */
    RTCDevice device = rtcNewDevice("threads=1");
    if (!device) {
        fprintf(stderr, "embree_single_ray: rtcNewDevice failed\n");
        return 1;
    }
    rtcSetDeviceErrorFunction(device, on_error, NULL);
    RTCScene scene = make_scene(device, tris, tri_count);

    /* The rays of each kind, in their order of the file. */
    size_t *by_kind[2];
    size_t kind_count[2] = {0, 0};
    by_kind[0] = (size_t *)malloc(ray_count * sizeof(size_t) + 1);
    by_kind[1] = (size_t *)malloc(ray_count * sizeof(size_t) + 1);
    for (size_t i = 0; i < ray_count; ++i) {
        int k = rays[8 * i + 7] != 0.0f;
        by_kind[k][kind_count[k]++] = i;
    }

    /* Answers, untimed (this run also brings the tree into the caches, as a warm-up). */
    float *hit_t = (float *)malloc(ray_count * sizeof(float) + 1);
    unsigned *hit_tri = (unsigned *)malloc(ray_count * sizeof(unsigned) + 1);
    for (size_t i = 0; i < ray_count; ++i) {
        const float *r = rays + 8 * i;
        if (r[7] != 0.0f) {
            hit_t[i] = occluded(scene, r) ? 0.0f : INFINITY;
            hit_tri[i] = 0xffffffffu;
        } else {
            hit_t[i] = closest(scene, r, &hit_tri[i]);
        }
    }
    FILE *out = fopen(argv[3], "wb");
    if (!out || fwrite(hit_t, sizeof(float), ray_count, out) != ray_count ||
        fwrite(hit_tri, sizeof(unsigned), ray_count, out) != ray_count || fclose(out) != 0) {
        fprintf(stderr, "embree_single_ray: cannot write %s\n", argv[3]);
        return 1;
    }
    printf("{\"ready\": true, \"triangles\": %zu, \"rays\": %zu}\n", tri_count, ray_count);
    fflush(stdout);

    char line[64];
    while (fgets(line, sizeof line, stdin)) {
        if (strncmp(line, "run", 3) != 0)
            continue;
        double rate[2][2];
        /* Summed into a value printed below, so that no query can be left out as unused. */
        double sink = 0.0;
        for (int k = 0; k < 2; ++k) {
            double wall = seconds(CLOCK_MONOTONIC), cpu = seconds(CLOCK_THREAD_CPUTIME_ID);
            for (size_t j = 0; j < kind_count[k]; ++j) {
                const float *r = rays + 8 * by_kind[k][j];
                if (k == 0) {
                    unsigned triangle;
                    sink += closest(scene, r, &triangle) < INFINITY;
                } else {
                    sink += occluded(scene, r);
                }
            }
            wall = seconds(CLOCK_MONOTONIC) - wall;
            cpu = seconds(CLOCK_THREAD_CPUTIME_ID) - cpu;
            rate[k][0] = kind_count[k] / (wall > 1e-9 ? wall : 1e-9);
            rate[k][1] = kind_count[k] / (cpu > 1e-9 ? cpu : 1e-9);
        }
        printf("{\"closest\": {\"rays\": %zu, \"per_s\": %.6g, \"per_cpu_s\": %.6g}, "
               "\"shadow\": {\"rays\": %zu, \"per_s\": %.6g, \"per_cpu_s\": %.6g}, "
               "\"hits\": %.0f}\n",
               kind_count[0], rate[0][0], rate[0][1], kind_count[1], rate[1][0], rate[1][1], sink);
        fflush(stdout);
    }
    rtcReleaseScene(scene);
    rtcReleaseDevice(device);
    return 0;
}
