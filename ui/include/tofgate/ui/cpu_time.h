#pragma once
// CPU time of this process's threads, for the display governor and the display statistics
// (issue 6: the share of a core the GUI thread and the software GL rasteriser take).
namespace tofgate::ui {

/// CPU time (s) of the calling thread (getrusage RUSAGE_THREAD, user + system).
double threadCpuS();

/// CPU time (s) of the software GL rasteriser's worker threads in this process (Mesa names
/// them llvmpipe-N / softpipe); 0 with a GPU. From /proc/self/task/*/stat (utime + stime).
double rasteriserCpuS();

}  // namespace tofgate::ui
