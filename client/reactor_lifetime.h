// When a client stream's gRPC reactor may be used from outside its reactions, and when it may be
// deleted: the bookkeeping MotionStream's and MultiStream's calls share.
//
// The reactor takes a hold (AddHold) before StartCall. Another thread uses it (Start*, TryCancel)
// only between Use() and Unuse(). Once its read side has ended nothing new is started, the hold
// is removed when no one uses it (so OnDone can come), and the reactor is deleted once gRPC is
// done with it (OnDone) and no one uses it. Every method is called with the stream's mutex held;
// what they return (RemoveHold, delete) is done after releasing it, since gRPC may run reactions
// inline.
#ifndef TDBN_CLIENT_REACTOR_LIFETIME_H_
#define TDBN_CLIENT_REACTOR_LIFETIME_H_

namespace tdbn::client {

class ReactorLifetime {
 public:
  struct Next {
    bool remove_hold = false;  // call RemoveHold()
    bool delete_now = false;   // delete the reactor
  };

  void Use() { ++in_use_; }
  Next Unuse() {
    --in_use_;
    return {TakeHold(), done_ && in_use_ == 0};
  }
  // OnReadDone(false): start nothing more.
  Next ReadSideEnded() {
    closing_ = true;
    return {TakeHold(), false};
  }
  // OnDone: true if the reactor can be deleted now (else the last Unuse() says so).
  bool Done() {
    done_ = true;
    return in_use_ == 0;
  }
  bool closing() const { return closing_; }

 private:
  bool TakeHold() {
    if (!closing_ || hold_removed_ || in_use_ > 0) return false;
    hold_removed_ = true;
    return true;
  }

  bool closing_ = false;  // the read side has ended
  bool hold_removed_ = false;
  bool done_ = false;
  int in_use_ = 0;
};

}  // namespace tdbn::client

#endif  // TDBN_CLIENT_REACTOR_LIFETIME_H_
