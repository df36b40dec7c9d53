// Structural pre-check of texture files before they reach OpenImageIO (issue #9: bad input gives one
// located error line). libpng prints "libpng error: ..." to stderr by itself (OIIO 2.4 installs no
// error callback) for truncated or 0x0 PNGs; this check refuses such files first with an InputError
// naming the file, so only lodgraph's own one-line error reaches the user.
#pragma once
#include <string>

namespace lodgraph::io {

// Throws InputError(what, path) when the file is missing, not a regular file, empty, or a PNG whose
// chunk structure is truncated / has a bad length / a 0-pixel IHDR / no IDAT or IEND. Other formats
// only get the existence and size checks (their readers report their own errors cleanly).
void checkImageFile(const std::string& path);

}  // namespace lodgraph::io
