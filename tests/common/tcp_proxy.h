// A TCP forwarder for tests: accepts on 127.0.0.1:<free port>, relays each connection to a target
// port, and can reset every open connection at once (RST), as a network failure would.
#ifndef TDBN_TESTS_COMMON_TCP_PROXY_H_
#define TDBN_TESTS_COMMON_TCP_PROXY_H_

#include <atomic>
#include <mutex>
#include <thread>
#include <utility>
#include <vector>

namespace tdbn::testing {

class TcpProxy {
 public:
  explicit TcpProxy(int target_port);
  ~TcpProxy();

  int port() const { return port_; }
  // Resets (SO_LINGER 0 + close) every relayed connection; new ones are still accepted.
  void ResetAll();
  // The connections open now stop relaying: what either side sends is read and dropped, and
  // nothing is closed, as when a network path goes dead silently. New ones relay as before.
  void BlackholeAll();
  // The connections open now stop relaying what the server sends (it is read and dropped), while
  // what the client sends still reaches the server: requests arrive, their replies are lost.
  void DropRepliesAll();
  int connections_accepted() const { return accepted_; }

 private:
  void Run();

  int target_port_;
  int listen_fd_ = -1;
  int port_ = 0;
  int wake_[2] = {-1, -1};
  std::atomic<bool> stop_{false};
  std::atomic<bool> reset_{false};
  std::atomic<bool> blackhole_{false};
  std::atomic<bool> drop_replies_{false};
  std::atomic<int> accepted_{0};
  std::thread thread_;
};

}  // namespace tdbn::testing

#endif  // TDBN_TESTS_COMMON_TCP_PROXY_H_
