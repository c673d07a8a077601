// A minimal C# client of the origami-haptics bridge (docs/bridge.md), for Unity (2021 LTS or newer, .NET Standard
// 2.1 / .NET Framework API level) or any .NET: System.Net.WebSockets (WebSocket.CreateFromStream, on a socket with
// TCP_NODELAY) and hand-written JSON, so it needs no package. C# 7.2 at most (what Mono's mcs compiles; Unity 2021
// takes C# 9). Unity: put this file into Assets/; its BridgeBehaviour (at the end, #if UNITY_5_3_OR_NEWER) sends
// the scene at Start, the kinematic object's pose every frame, and logs the wrench.
//
// Outside Unity it is a console program that runs the sequence of examples/bridge/bridge_client.c:
//
//   mcs -out:OrigamiBridgeClient.exe OrigamiBridgeClient.cs      (Mono; or csc, or a .NET console project)
//   ohd bridge &                                                  (the simulated device on ws://127.0.0.1:8765)
//   mono OrigamiBridgeClient.exe [ws://127.0.0.1:8765] [N]        (the token, if any, from $OHD_BRIDGE_TOKEN)
//
// It says hello, sends a scene (a ground plane and a kinematic box) and a finger 5 mm above the box, waits for the
// scene_ack, then moves the box up 10 mm at 10 mm/s into the finger at 90 Hz, with its velocity, and holds it,
// printing every 10th state (session, device.state, contact, wrench). Given N, it then times N round trips (a ping
// every 3 ms, answered once the haptic loop has applied it) while it streams the box's pose at 90 Hz, and prints
// their median, 99th percentile and maximum as the C client does. It ends with bye and a normal close. Exit status:
// 0 if the scene was acknowledged, a normal force was rendered and every ping came back; 1 otherwise.
//
// Frames: Unity is left-handed, y up, metres; the bridge is right-handed, z up, metres. ToBridge() maps a Unity
// position (x, y, z) to the bridge's (x, z, y) and a rotation accordingly; set the bridge's world-from-tracker frame
// (a "frame" message) if your tracker reports in another frame. Values are found in the JSON by key instead of
// parsed (no package needed): a real application should use a JSON library.
using System;
using System.Collections.Concurrent;
using System.Collections.Generic;
using System.Diagnostics;
using System.Globalization;
using System.IO;
using System.Net.Security;
using System.Net.Sockets;
using System.Net.WebSockets;
using System.Security.Cryptography;
using System.Text;
using System.Threading;
using System.Threading.Tasks;

namespace OrigamiHaptics
{
    /// <summary>One connection to the bridge; thread-safe sends, a background receive loop.</summary>
    public sealed class BridgeClient : IDisposable
    {
        readonly TcpClient tcp;
        readonly WebSocket ws;
        readonly SemaphoreSlim sendLock = new SemaphoreSlim(1, 1);
        readonly CancellationTokenSource cts = new CancellationTokenSource();
        readonly object stateLock = new object();
        // waiters for a pong (by ping id) and for a scene_ack (by scene seq): completed with the arrival time
        // [Stopwatch ticks] taken in the receive loop, so a busy thread pool does not count in a round trip
        readonly ConcurrentDictionary<long, TaskCompletionSource<long>> pongs =
            new ConcurrentDictionary<long, TaskCompletionSource<long>>();
        readonly ConcurrentDictionary<long, TaskCompletionSource<string>> acks =
            new ConcurrentDictionary<long, TaskCompletionSource<string>>();
        readonly TaskCompletionSource<string> welcome = new TaskCompletionSource<string>();
        Task receiving = Task.CompletedTask;
        string lastState, lastSceneAck, lastError;
        long nextPing, nextScene;
        int states;

        /// <summary>The server's welcome (client_id, controls, rate, limits); null before it came.</summary>
        public string Welcome => welcome.Task.Status == TaskStatus.RanToCompletion ? welcome.Task.Result : null;
        /// <summary>The last error reply (code, message, count); null if none.</summary>
        public string LastError { get { lock (stateLock) return lastError; } }
        /// <summary>The last scene_ack: the scene is live (docs/bridge.md, item 9); null before.</summary>
        public string LastSceneAck { get { lock (stateLock) return lastSceneAck; } }
        /// <summary>The latest state message; null before the first.</summary>
        public string LastState { get { lock (stateLock) return lastState; } }
        /// <summary>State messages received so far.</summary>
        public int States { get { lock (stateLock) return states; } }

        static string F(double v) => v.ToString("R", CultureInfo.InvariantCulture);

        /// <summary>A JSON string literal: quotes, backslashes and control characters escaped (RFC 8259).</summary>
        public static string Str(string s)
        {
            var sb = new StringBuilder(s.Length + 2);
            sb.Append('"');
            foreach (char ch in s)
            {
                switch (ch)
                {
                    case '"': sb.Append("\\\""); break;
                    case '\\': sb.Append("\\\\"); break;
                    case '\n': sb.Append("\\n"); break;
                    case '\r': sb.Append("\\r"); break;
                    case '\t': sb.Append("\\t"); break;
                    default:
                        if (ch < 0x20) sb.Append("\\u").Append(((int)ch).ToString("x4", CultureInfo.InvariantCulture));
                        else sb.Append(ch);
                        break;
                }
            }
            return sb.Append('"').ToString();
        }

        BridgeClient(TcpClient tcp, WebSocket ws)
        {
            this.tcp = tcp;
            this.ws = ws;
        }

        /// <summary>Connect and say hello: rate [Hz] of the state stream asked for, heartbeat [s] (the command
        /// lifetime), token (needed by a server with one: --listen). Throws if no welcome comes within
        /// timeoutMs [ms] (a wrong token: the server's error reply is in the message).</summary>
        public static async Task<BridgeClient> Connect(string address, double rate = 90, double heartbeat = 0.25,
                                                       string token = null, int timeoutMs = 5000)
        {
            var uri = new Uri(address);
            if (uri.Scheme != "ws" && uri.Scheme != "wss")
                throw new ArgumentException("the bridge's address must be ws://HOST:PORT (or wss://), not " + address);
            // TCP_NODELAY: without it a small frame sent right behind another (a ping behind a pose) waits for the
            // first one's acknowledgement: measured with ClientWebSocket, which does not set it on Mono (Unity):
            // round trip p50 7.4 ms instead of ~1 ms. Hence the opening handshake here, on a socket of our own,
            // and WebSocket.CreateFromStream (.NET Standard 2.1) for the framing.
            var tcp = new TcpClient { NoDelay = true };
            BridgeClient c = null;
            try
            {
                var connecting = tcp.ConnectAsync(uri.Host, uri.Port);
                if (await Task.WhenAny(connecting, Task.Delay(timeoutMs)) != connecting)
                    throw new TimeoutException("no connection to " + address + " within " + timeoutMs + " ms");
                await connecting;
                Stream stream = tcp.GetStream();
                if (uri.Scheme == "wss")  // a TLS proxy in front of the bridge (untested: the tests use ws)
                {
                    var tls = new SslStream(stream);
                    await tls.AuthenticateAsClientAsync(uri.Host);
                    stream = tls;
                }
                await Handshake(stream, uri);
                var ws = WebSocket.CreateFromStream(stream, false, null, WebSocket.DefaultKeepAliveInterval);
                c = new BridgeClient(tcp, ws);
                c.receiving = Task.Run(c.ReceiveLoop);
                await c.Send("{\"type\":\"hello\",\"version\":1,\"client\":\"csharp\",\"rate\":" + F(rate) +
                             ",\"heartbeat\":" + F(heartbeat) +
                             (string.IsNullOrEmpty(token) ? "" : ",\"token\":" + Str(token)) + "}");
                // the welcome, or the receive loop ending (the server refused the hello and closed)
                await Task.WhenAny(c.welcome.Task, c.receiving, Task.Delay(timeoutMs));
                if (c.Welcome == null)
                    throw new InvalidOperationException("the bridge at " + address + " sent no welcome: " +
                                                        (c.LastError ?? "no reply within " + timeoutMs + " ms"));
                return c;
            }
            catch
            {
                if (c != null)
                {
                    c.cts.Cancel();
                    c.ws.Dispose();
                }
                tcp.Dispose();
                throw;
            }
        }

        // The client's opening handshake (RFC 6455 section 4.1): an HTTP upgrade request, then the server's 101
        // response, whose Sec-WebSocket-Accept must be the hash of our key. No Origin header: the bridge refuses
        // connections that carry one (they come from browsers) unless allowed.
        static async Task Handshake(Stream stream, Uri uri)
        {
            var nonce = new byte[16];
            using (var rng = RandomNumberGenerator.Create()) rng.GetBytes(nonce);
            var key = Convert.ToBase64String(nonce);
            var request = Encoding.ASCII.GetBytes("GET " + uri.PathAndQuery + " HTTP/1.1\r\nHost: " + uri.Authority +
                                                  "\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: " +
                                                  key + "\r\nSec-WebSocket-Version: 13\r\n\r\n");
            await stream.WriteAsync(request, 0, request.Length);
            // the response's head, a byte at a time: nothing after its blank line may be consumed here (it is the
            // first frame's)
            var head = new StringBuilder();
            var one = new byte[1];
            while (!head.ToString().EndsWith("\r\n\r\n", StringComparison.Ordinal))
            {
                if (head.Length > 8192)
                    throw new InvalidOperationException("the bridge's handshake response is over 8 KiB");
                if (await stream.ReadAsync(one, 0, 1) != 1)
                    throw new InvalidOperationException("the bridge closed the connection during the handshake");
                head.Append((char)one[0]);
            }
            var lines = head.ToString().Split(new[] { "\r\n" }, StringSplitOptions.RemoveEmptyEntries);
            if (!lines[0].StartsWith("HTTP/1.1 101", StringComparison.Ordinal))
                throw new InvalidOperationException("the bridge refused the WebSocket handshake: " + lines[0]);
            string accept;
            using (var sha1 = SHA1.Create())
                accept = Convert.ToBase64String(sha1.ComputeHash(Encoding.ASCII.GetBytes(
                    key + "258EAFA5-E914-47DA-95CA-C5AB0DC85B11")));
            bool accepted = false;
            foreach (var line in lines)
            {
                int colon = line.IndexOf(':');
                if (colon > 0 && string.Equals(line.Substring(0, colon).Trim(), "Sec-WebSocket-Accept",
                                               StringComparison.OrdinalIgnoreCase))
                    accepted = line.Substring(colon + 1).Trim() == accept;
            }
            if (!accepted)
                throw new InvalidOperationException("the server's Sec-WebSocket-Accept does not match our key");
        }

        /// <summary>Send one message (a JSON object) as a text frame; sends are serialised.</summary>
        public Task Send(string json) => Send(json, cts.Token);

        async Task Send(string json, CancellationToken token)
        {
            var bytes = Encoding.UTF8.GetBytes(json);
            await sendLock.WaitAsync(token);
            try { await ws.SendAsync(new ArraySegment<byte>(bytes), WebSocketMessageType.Text, true, token); }
            finally { sendLock.Release(); }
        }

        async Task ReceiveLoop()
        {
            var buf = new byte[1 << 16];
            var frame = new MemoryStream();  // bytes, decoded once whole: a character may span two fragments
            try
            {
                while (ws.State == WebSocketState.Open || ws.State == WebSocketState.CloseSent)
                {
                    var r = await ws.ReceiveAsync(new ArraySegment<byte>(buf), cts.Token);
                    long arrived = Stopwatch.GetTimestamp();
                    if (r.MessageType == WebSocketMessageType.Close) break;
                    frame.Write(buf, 0, r.Count);
                    if (!r.EndOfMessage) continue;
                    var m = Encoding.UTF8.GetString(frame.GetBuffer(), 0, (int)frame.Length);
                    frame.SetLength(0);
                    Dispatch(m, arrived);
                }
            }
            catch (OperationCanceledException) { }
            catch (WebSocketException) { }
            catch (ObjectDisposedException) { }
        }

        void Dispatch(string m, long arrived)
        {
            TaskCompletionSource<long> pong;
            TaskCompletionSource<string> ack;
            var type = Text(m, "type");
            if (type == "state") lock (stateLock) { lastState = m; states++; }
            else if (type == "pong")
            {
                var id = Number(m, "id");
                if (id.HasValue && pongs.TryRemove((long)id.Value, out pong)) pong.TrySetResult(arrived);
            }
            else if (type == "scene_ack")
            {
                lock (stateLock) lastSceneAck = m;
                var seq = Number(m, "seq");
                if (seq.HasValue && acks.TryRemove((long)seq.Value, out ack)) ack.TrySetResult(m);
            }
            else if (type == "welcome") welcome.TrySetResult(m);
            else if (type == "error") lock (stateLock) lastError = m;
        }

        /// <summary>The whole scene, replacing the one before: object specs as JSON objects (see docs/bridge.md),
        /// e.g. <see cref="Box"/>, <see cref="Plane"/>. Returns the scene's seq, for <see cref="SceneAck"/>.</summary>
        public async Task<long> SendScene(params string[] objects)
        {
            long seq = Interlocked.Increment(ref nextScene);
            acks[seq] = new TaskCompletionSource<string>();
            await Send("{\"type\":\"scene\",\"seq\":" + seq + ",\"objects\":[" + string.Join(",", objects) + "]}");
            return seq;
        }

        /// <summary>The scene_ack of scene seq (its text), once the loop renders that scene; null if none came
        /// within timeoutMs [ms] (a refused scene gets an error reply instead: <see cref="LastError"/>).</summary>
        public async Task<string> SceneAck(long seq, int timeoutMs = 5000)
        {
            TaskCompletionSource<string> ack;
            if (!acks.TryGetValue(seq, out ack))  // already here, or never sent
            {
                var last = LastSceneAck;
                return last != null && Number(last, "seq") == seq ? last : null;
            }
            var done = await Task.WhenAny(ack.Task, Task.Delay(timeoutMs));
            return done == ack.Task ? ack.Task.Result : null;
        }

        /// <summary>One round trip [ms]: a ping, answered with a pong once the haptic loop has applied it and
        /// everything sent before it. Throws TimeoutException if no pong came within timeoutMs [ms].</summary>
        public async Task<double> Ping(int timeoutMs = 1000)
        {
            long id = Interlocked.Increment(ref nextPing);
            var pong = new TaskCompletionSource<long>();
            pongs[id] = pong;
            long sent = Stopwatch.GetTimestamp();
            await Send("{\"type\":\"ping\",\"id\":" + id + "}");
            if (await Task.WhenAny(pong.Task, Task.Delay(timeoutMs)) != pong.Task)
            {
                pongs.TryRemove(id, out pong);
                throw new TimeoutException("no pong for ping " + id + " within " + timeoutMs + " ms");
            }
            return (pong.Task.Result - sent) * 1e3 / Stopwatch.Frequency;
        }

        public static string Box(string id, string motion, double[] centre, double[] halfExtents, double stiffness = 500) =>
            "{\"id\":" + Str(id) + ",\"type\":\"box\",\"motion\":" + Str(motion) + ",\"centre\":" + Arr(centre) +
            ",\"half_extents\":" + Arr(halfExtents) + ",\"stiffness\":" + F(stiffness) + "}";

        public static string Plane(string id) => "{\"id\":" + Str(id) + ",\"type\":\"plane\"}";

        /// <summary>Pose x, y, z [m], qw, qx, qy, qz and twist vx, vy, vz [m/s], wx, wy, wz [rad/s], bridge frame;
        /// t [s] is your clock.</summary>
        public Task SendPose(string id, double[] pose, double[] twist, double t) =>
            Send("{\"type\":\"pose\",\"t\":" + F(t) + ",\"objects\":[{\"id\":" + Str(id) + ",\"pose\":" + Arr(pose) +
                 (twist != null ? ",\"velocity\":" + Arr(twist) : "") + "}]}");

        /// <summary>Finger poses in the tracker frame (the simulated device's tracker).</summary>
        public Task SendFinger(double[] pose) => Send("{\"type\":\"fingers\",\"fingers\":[" + Arr(pose) + "]}");

        public Task Heartbeat() => Send("{\"type\":\"heartbeat\"}");

        /// <summary>The commanded wrench on the finger, device frame (Fx, Fy, Fz [N], Mz [N m]) of the latest state;
        /// null before the first.</summary>
        public double[] Wrench()
        {
            var s = LastState;
            return s == null ? null : Numbers(s, "wrench", 4);
        }

        static string Arr(double[] v)
        {
            var parts = new string[v.Length];
            for (int i = 0; i < v.Length; i++) parts[i] = F(v[i]);
            return "[" + string.Join(",", parts) + "]";
        }

        // Values by key in the server's compact JSON ("key":value, no spaces). "key" matches only that key:
        // "wrench":[ is not found in "finger_wrench":[ (the quote before the key is part of what is looked for).
        static int After(string json, string key, string open)
        {
            int i = json.IndexOf("\"" + key + "\":" + open, StringComparison.Ordinal);
            return i < 0 ? -1 : i + key.Length + 3 + open.Length;
        }

        /// <summary>The first n numbers of the array "key":[...] (null entries as NaN); null if absent or shorter.</summary>
        public static double[] Numbers(string json, string key, int n)
        {
            int i = After(json, key, "[");
            int j = i < 0 ? -1 : json.IndexOf(']', i);
            if (j < 0) return null;
            var parts = json.Substring(i, j - i).Split(',');
            if (parts.Length < n) return null;
            var v = new double[n];
            for (int k = 0; k < n; k++)
            {
                double x;
                bool ok = double.TryParse(parts[k], NumberStyles.Float, CultureInfo.InvariantCulture, out x);
                v[k] = ok ? x : double.NaN;
            }
            return v;
        }

        /// <summary>The number "key":x; null if absent or not a number.</summary>
        public static double? Number(string json, string key)
        {
            int i = After(json, key, "");
            if (i < 0) return null;
            int j = i;
            while (j < json.Length && "+-.0123456789eE".IndexOf(json[j]) >= 0) j++;
            double x;
            return double.TryParse(json.Substring(i, j - i), NumberStyles.Float, CultureInfo.InvariantCulture, out x)
                ? x : (double?)null;
        }

        /// <summary>The string "key":"..." (up to the next quote: escapes are not undone); null if absent.</summary>
        public static string Text(string json, string key)
        {
            int i = After(json, key, "\"");
            int j = i < 0 ? -1 : json.IndexOf('"', i);
            return j < 0 ? null : json.Substring(i, j - i);
        }

        public static double[] ToBridge(double x, double y, double z) => new[] { x, z, y };

        /// <summary>Say bye and close, without blocking the caller (Unity's main thread must not wait on the
        /// network): await it where you can; the bye goes out before the close, and the whole takes at most
        /// about a second on a connection that no longer answers.</summary>
        public async Task CloseAsync()
        {
            try
            {
                using (var timeout = new CancellationTokenSource(1000))
                {
                    await Send("{\"type\":\"bye\"}", timeout.Token);
                    await ws.CloseOutputAsync(WebSocketCloseStatus.NormalClosure, "bye", timeout.Token);
                    // the server ends the session at the bye and closes: wait for its close frame, briefly
                    await Task.WhenAny(receiving, Task.Delay(1000));
                }
            }
            catch (Exception) { }  // already closed: the server treats it as a disconnect and fades the force
            finally
            {
                cts.Cancel();
                ws.Dispose();
                tcp.Dispose();
            }
        }

        /// <summary>Non-blocking: starts <see cref="CloseAsync"/> and returns at once.</summary>
        public void Dispose() => _ = CloseAsync();
    }

#if !UNITY_5_3_OR_NEWER
    static class Program
    {
        static int Main(string[] args) => Run(args).GetAwaiter().GetResult();

        static string Fmt(string format, params object[] values) =>
            string.Format(CultureInfo.InvariantCulture, format, values);

        static async Task<int> Run(string[] args)
        {
            var address = args.Length > 0 ? args[0] : "ws://127.0.0.1:8765";
            int pings = args.Length > 1 ? int.Parse(args[1], CultureInfo.InvariantCulture) : 0;
            BridgeClient c;
            const double rate = 90;  // states per second asked for: one a frame
            var token = Environment.GetEnvironmentVariable("OHD_BRIDGE_TOKEN");
            try { c = await BridgeClient.Connect(address, rate, token: token); }
            catch (Exception e) when (e is InvalidOperationException || e is TimeoutException || e is SocketException ||
                                      e is IOException || e is WebSocketException)
            {
                Console.Error.WriteLine("cannot connect: " + e.Message);
                return 1;
            }
            var w0 = c.Welcome;
            Console.WriteLine(Fmt("welcome: client_id {0}, controls {1}, rate {2} Hz",
                                  BridgeClient.Number(w0, "client_id"),
                                  w0.Contains("\"controls\":true") ? "true" : "false", BridgeClient.Number(w0, "rate")));
            int status = 1;
            try
            {
                // a ground plane and a 40 mm box whose top is at z = 0.03 m; the fingertip (radius 8 mm) at
                // z = 0.043 m, its surface 5 mm above the box: the box then rises 10 mm, 5 mm into it
                long seq = await c.SendScene(BridgeClient.Plane("ground"),
                                             BridgeClient.Box("box", "kinematic", new[] { 0, 0, 0.01 }, new[] { 0.02, 0.02, 0.02 }));
                await c.SendFinger(new[] { 0, 0, 0.043, 1, 0, 0, 0.0 });
                var ack = await c.SceneAck(seq);
                if (ack == null)
                {
                    Console.WriteLine("no scene_ack: " + (c.LastError ?? "none within 5 s"));
                    return 1;
                }
                Console.WriteLine(Fmt("scene_ack: seq {0}, session {1}, fade_in {2:F2} s", BridgeClient.Number(ack, "seq"),
                                      BridgeClient.Number(ack, "session"), BridgeClient.Number(ack, "fade_in")));
                var clock = Stopwatch.StartNew();
                double fzMax = 0;
                int printed = -1, states0 = c.States;
                // the frame loop, 90 Hz: 10 mm/s for 1 s, then held for 0.6 s (the fade-in, 0.5 s, is over by then)
                for (long frame = 0; clock.Elapsed.TotalSeconds < 1.6; frame++)
                {
                    double t = clock.Elapsed.TotalSeconds, v = t < 1 ? 0.01 : 0.0;
                    await c.SendPose("box", new[] { 0, 0, 0.01 + 0.01 * Math.Min(t, 1.0), 1, 0, 0, 0 },
                                     new[] { 0, 0, v, 0, 0, 0 }, t);
                    var s = c.LastState;
                    var w = s == null ? null : BridgeClient.Numbers(s, "wrench", 4);
                    if (w != null)
                    {
                        fzMax = Math.Max(fzMax, w[2]);
                        int n = c.States;
                        if (n / 10 != printed)  // about every 10th state
                        {
                            printed = n / 10;
                            var contact = BridgeClient.Numbers(s, "contact", 1);
                            Console.WriteLine(Fmt("state: session {0}, device.state {1}, contact {2}, wrench Fx {3:F4} N  " +
                                                  "Fy {4:F4} N  Fz {5:F4} N  Mz {6:F5} N m", BridgeClient.Number(s, "session"),
                                                  BridgeClient.Text(s, "state"), contact == null ? double.NaN : contact[0],
                                                  w[0], w[1], w[2], w[3]));
                        }
                    }
                    await Task.Delay(TimeSpan.FromSeconds(Math.Max(0, (frame + 1) / 90.0 - clock.Elapsed.TotalSeconds)));
                }
                int got = c.States - states0;
                double span = clock.Elapsed.TotalSeconds;
                Console.WriteLine(Fmt("max Fz {0:F4} N over {1} state messages", fzMax, got));
                // the stream is paced, not queued: on a loaded machine fewer states come than asked (docs/bridge.md)
                Console.WriteLine(Fmt("states: {0} in {1:F2} s: {2:F1}/s (asked for {3})", got, span, got / span, rate));
                int pongs = pings > 0 ? await RoundTrips(c, pings) : 0;
                status = fzMax > 0 && pongs == pings ? 0 : 1;
                return status;
            }
            finally
            {
                await c.CloseAsync();  // a console program awaits the bye and the close before it exits
                Console.WriteLine("bye: closed, " + (status == 0 ? "done" : "failed"));
            }
        }

        // n round trips, a ping every 3 ms, while a frame loop streams the box's pose at 90 Hz (bobbing 0.5 mm
        // at 1 mm/s under the finger, as the C client does); prints them as the C client does; returns how many came
        static async Task<int> RoundTrips(BridgeClient c, int n)
        {
            var stop = new CancellationTokenSource();
            var frames = Task.Run(async () =>
            {
                var clock = Stopwatch.StartNew();
                for (long frame = 0; !stop.IsCancellationRequested; frame++)
                {
                    double t = clock.Elapsed.TotalSeconds, phase = t - Math.Floor(t);
                    double z = 0.02 + (phase < 0.5 ? 0.001 * phase : 0.001 * (1.0 - phase)), v = phase < 0.5 ? 0.001 : -0.001;
                    await c.SendPose("box", new[] { 0, 0, z, 1, 0, 0, 0 }, new[] { 0, 0, v, 0, 0, 0 }, t);
                    await Task.Delay(TimeSpan.FromSeconds(Math.Max(0, (frame + 1) / 90.0 - clock.Elapsed.TotalSeconds)));
                }
            });
            var rtt = new List<double>(n);
            for (int i = 0; i < n; i++)
            {
                try { rtt.Add(await c.Ping()); }
                catch (TimeoutException e) { Console.Error.WriteLine(e.Message); }
                await Task.Delay(3);
            }
            stop.Cancel();
            await frames;
            if (rtt.Count > 0)
            {
                rtt.Sort();
                int k = rtt.Count;
                Console.WriteLine(Fmt("round trip: n {0} p50 {1:F3} ms p99 {2:F3} ms max {3:F3} ms", k, rtt[k / 2],
                                      rtt[(int)(0.99 * (k - 1))], rtt[k - 1]));
            }
            return rtt.Count;
        }
    }
#else
    /// <summary>Unity: attach to the GameObject the device's finger touches; it becomes a kinematic box.</summary>
    public class BridgeBehaviour : UnityEngine.MonoBehaviour
    {
        public string address = "ws://127.0.0.1:8765";
        // the shared token of a server on a network (--listen); empty: $OHD_BRIDGE_TOKEN, or none on loopback
        public string token = "";
        public UnityEngine.Transform finger;   // the tracked fingertip (the simulated device takes it from here)
        BridgeClient client;                   // set once the scene is sent: Update sends poses only then
        UnityEngine.Vector3 lastPos;

        async void Start()
        {
            var t = string.IsNullOrEmpty(token) ? Environment.GetEnvironmentVariable("OHD_BRIDGE_TOKEN") : token;
            var c = await BridgeClient.Connect(address, token: t);
            var p = transform.position;
            var s = transform.lossyScale * 0.5f;
            await c.SendScene(BridgeClient.Plane("ground"),
                BridgeClient.Box(name, "kinematic", BridgeClient.ToBridge(p.x, p.y, p.z), new double[] { s.x, s.z, s.y }));
            lastPos = p;
            client = c;
        }

        void Update()
        {
            if (client == null) return;
            var p = transform.position;
            var v = (p - lastPos) / UnityEngine.Mathf.Max(UnityEngine.Time.deltaTime, 1e-4f);
            lastPos = p;
            var q = transform.rotation;  // left-handed y-up → right-handed z-up: swap y and z, negate the angle
            var pose = new double[] { p.x, p.z, p.y, q.w, -q.x, -q.z, -q.y };
            _ = client.SendPose(name, pose, new double[] { v.x, v.z, v.y, 0, 0, 0 }, UnityEngine.Time.timeAsDouble);
            if (finger != null)
            {
                var f = finger.position;
                var fq = finger.rotation;
                _ = client.SendFinger(new double[] { f.x, f.z, f.y, fq.w, -fq.x, -fq.z, -fq.y });
            }
            var w = client.Wrench();
            if (w != null) UnityEngine.Debug.Log($"wrench Fz {w[2]:F3} N");
        }

        void OnDestroy() => client?.Dispose();  // non-blocking: bye, then close; the force fades to zero
    }
#endif
}
