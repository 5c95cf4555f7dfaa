// OverwriteFrame: copies a received frame into one that is reused frame after frame, field by
// field and without Clear() (which frees a frame's control and root motion for the next copy to
// allocate again), so a client delivering tens of thousands of frames a second allocates nothing
// per frame once its frames have their shape.
#ifndef TDBN_CLIENT_FRAME_COPY_H_
#define TDBN_CLIENT_FRAME_COPY_H_

#include "tdbn/v1/motion_service.pb.h"

namespace tdbn {

// Afterwards `*dst` equals `src` (same serialisation; unknown fields are not copied).
void OverwriteFrame(const v1::Frame& src, v1::Frame* dst);

}  // namespace tdbn

#endif  // TDBN_CLIENT_FRAME_COPY_H_
