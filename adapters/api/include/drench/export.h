/* DRENCH_API marks what libdrench.so exports; everything else in it is hidden (-fvisibility=hidden and a
 * version script), so a solver links against the API alone. */
#ifndef DRENCH_EXPORT_H
#define DRENCH_EXPORT_H
#if defined(__GNUC__) || defined(__clang__)
#define DRENCH_API __attribute__((visibility("default")))
#define DRENCH_LOCAL __attribute__((visibility("hidden")))
#else
#define DRENCH_API
#define DRENCH_LOCAL
#endif
#endif
