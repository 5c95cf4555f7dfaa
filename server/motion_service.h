// The gRPC edge: tdbn.v1.MotionService on the callback API. Handlers only translate between the
// wire and SessionRegistry / Session; one ServerBidiReactor per StreamMotion call.
#ifndef TDBN_SERVER_MOTION_SERVICE_H_
#define TDBN_SERVER_MOTION_SERVICE_H_

#include <memory>
#include <set>
#include <string>
#include <thread>

#include "absl/time/time.h"
#include "core/util/mutex.h"
#include "server/model_repository.h"
#include "server/pacing_loop.h"
#include "server/session_registry.h"
#include "tdbn/v1/motion_service.grpc.pb.h"

namespace tdbn::server {

class StreamHandle;

// Every method is registered raw (bytes in and out) and parsed by MotionServiceImpl, so a request
// that is not a valid message gets INVALID_ARGUMENT naming its type: gRPC's typed callback
// handlers answer UNIMPLEMENTED before any code of ours runs. StreamMotion writes its frames as
// the bytes each frame was serialised to when generated (server/frame_wire.h).
using MotionServiceBase = v1::MotionService::WithRawCallbackMethod_ListModels<
    v1::MotionService::WithRawCallbackMethod_GetModel<
        v1::MotionService::WithRawCallbackMethod_CreateSession<
            v1::MotionService::WithRawCallbackMethod_GetSession<
                v1::MotionService::WithRawCallbackMethod_CloseSession<
                    v1::MotionService::WithRawCallbackMethod_UpdateControl<
                        v1::MotionService::WithRawCallbackMethod_GetStats<
                            v1::MotionService::WithRawCallbackMethod_StreamMotion<
                                v1::MotionService::Service>>>>>>>>;

class MotionServiceImpl final : public MotionServiceBase {
 public:
  // `auth_token` empty = no authentication.
  MotionServiceImpl(const ModelRepository* models, SessionRegistry* registry,
                    std::string auth_token);

  // Refuses new calls with UNAVAILABLE and ends every open stream with UNAVAILABLE
  // "server shutting down".
  void BeginShutdown();

  // Ends, from now on, every stream whose write has been outstanding for `timeout` (the client
  // stopped reading and flow control holds the write back) with DEADLINE_EXCEEDED; the session
  // stays resumable. Checked on a thread of its own every timeout/4. Zero = never.
  void StartStallWatchdog(absl::Duration timeout);
  ~MotionServiceImpl() override;  // stops the watchdog

  grpc::ServerUnaryReactor* ListModels(grpc::CallbackServerContext* ctx,
                                       const grpc::ByteBuffer* request,
                                       grpc::ByteBuffer* response) override;
  grpc::ServerUnaryReactor* GetModel(grpc::CallbackServerContext* ctx,
                                     const grpc::ByteBuffer* request,
                                     grpc::ByteBuffer* response) override;
  grpc::ServerUnaryReactor* CreateSession(grpc::CallbackServerContext* ctx,
                                          const grpc::ByteBuffer* request,
                                          grpc::ByteBuffer* response) override;
  grpc::ServerUnaryReactor* GetSession(grpc::CallbackServerContext* ctx,
                                       const grpc::ByteBuffer* request,
                                       grpc::ByteBuffer* response) override;
  grpc::ServerUnaryReactor* CloseSession(grpc::CallbackServerContext* ctx,
                                         const grpc::ByteBuffer* request,
                                         grpc::ByteBuffer* response) override;
  grpc::ServerUnaryReactor* UpdateControl(grpc::CallbackServerContext* ctx,
                                          const grpc::ByteBuffer* request,
                                          grpc::ByteBuffer* response) override;
  grpc::ServerUnaryReactor* GetStats(grpc::CallbackServerContext* ctx,
                                     const grpc::ByteBuffer* request,
                                     grpc::ByteBuffer* response) override;
  grpc::ServerBidiReactor<grpc::ByteBuffer, grpc::ByteBuffer>* StreamMotion(
      grpc::CallbackServerContext* ctx) override;

  // For reactors.
  grpc::Status CheckCall(grpc::CallbackServerContext* ctx) const;
  SessionRegistry* registry() { return registry_; }
  bool Register(const std::shared_ptr<StreamHandle>& handle);
  void Unregister(const std::shared_ptr<StreamHandle>& handle);

 private:
  template <class Request, class Response>
  using Handler = grpc::Status (MotionServiceImpl::*)(grpc::CallbackServerContext*, const Request*,
                                                      Response*);
  // Authenticates, parses the request, runs `handler`, serializes its response, finishes.
  template <class Request, class Response>
  grpc::ServerUnaryReactor* Unary(grpc::CallbackServerContext* ctx,
                                  const grpc::ByteBuffer* raw_request,
                                  grpc::ByteBuffer* raw_response,
                                  Handler<Request, Response> handler);
  grpc::Status HandleListModels(grpc::CallbackServerContext* ctx, const v1::ListModelsRequest* req,
                                v1::ListModelsResponse* resp);
  grpc::Status HandleGetModel(grpc::CallbackServerContext* ctx, const v1::GetModelRequest* req,
                              v1::GetModelResponse* resp);
  grpc::Status HandleCreateSession(grpc::CallbackServerContext* ctx,
                                   const v1::CreateSessionRequest* req,
                                   v1::CreateSessionResponse* resp);
  grpc::Status HandleGetSession(grpc::CallbackServerContext* ctx, const v1::GetSessionRequest* req,
                                v1::GetSessionResponse* resp);
  grpc::Status HandleCloseSession(grpc::CallbackServerContext* ctx,
                                  const v1::CloseSessionRequest* req,
                                  v1::CloseSessionResponse* resp);
  grpc::Status HandleUpdateControl(grpc::CallbackServerContext* ctx,
                                   const v1::UpdateControlRequest* req,
                                   v1::UpdateControlResponse* resp);
  grpc::Status HandleGetStats(grpc::CallbackServerContext* ctx, const v1::GetStatsRequest* req,
                              v1::GetStatsResponse* resp);
  void RunStallWatchdog(int64_t timeout_ns);

  const ModelRepository* const models_;
  SessionRegistry* const registry_;
  const std::string auth_token_;
  const int64_t start_ns_;
  mutable tdbn::Mutex mu_;
  bool shutting_down_ ABSL_GUARDED_BY(mu_) = false;
  std::set<std::shared_ptr<StreamHandle>> streams_ ABSL_GUARDED_BY(mu_);
  tdbn::Mutex watchdog_mu_;
  tdbn::CondVar watchdog_wake_;
  bool watchdog_stop_ ABSL_GUARDED_BY(watchdog_mu_) = false;
  std::thread watchdog_;
};

// The same code and message, the message cut at 1 KiB (it travels as metadata).
grpc::Status ToGrpcStatus(const absl::Status& status);

}  // namespace tdbn::server

#endif  // TDBN_SERVER_MOTION_SERVICE_H_
