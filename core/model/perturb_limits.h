// The sizes of perturbation Generator::Perturb takes, in frames: the one range the generator,
// the service (Perturb.delay_frames / duration_frames) and the clients check against.
#ifndef TDBN_CORE_MODEL_PERTURB_LIMITS_H_
#define TDBN_CORE_MODEL_PERTURB_LIMITS_H_

namespace tdbn::model {

// A delay of 0 would replay the part in phase, which changes nothing; 10,000 frames (250 s at
// 40 fps) is far beyond any cycle, and a seed clip must hold the delay plus the duration anyway.
inline constexpr int kMinPerturbDelayFrames = 1;
inline constexpr int kMaxPerturbDelayFrames = 10000;
inline constexpr int kMinPerturbDurationFrames = 1;
inline constexpr int kMaxPerturbDurationFrames = 100000;

}  // namespace tdbn::model

#endif  // TDBN_CORE_MODEL_PERTURB_LIMITS_H_
