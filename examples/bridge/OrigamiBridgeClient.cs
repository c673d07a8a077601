// A minimal C# client of the origami-haptics bridge (docs/bridge.md), for Unity (2021 LTS or newer, .NET Standard
// 2.1 / .NET Framework API level) or any .NET: System.Net.WebSockets.ClientWebSocket and hand-written JSON, so it
// needs no package. Unity: put this file into Assets/; its BridgeBehaviour (at the end, #if UNITY_5_3_OR_NEWER)
// sends the scene at Start, the kinematic object's pose every frame, and logs the wrench.
// Outside Unity it is a console program: `csc OrigamiBridgeClient.cs` (or mcs), run against `ohd bridge`.
//
// Frames: Unity is left-handed, y up, metres; the bridge is right-handed, z up, metres. ToBridge() maps a Unity
// position (x, y, z) to the bridge's (x, z, y) and a rotation accordingly; set the bridge's world-from-tracker frame
// (a "frame" message) if your tracker reports in another frame.
using System;
using System.Globalization;
using System.Net.WebSockets;
using System.Text;
using System.Threading;
using System.Threading.Tasks;

namespace OrigamiHaptics
{
    /// <summary>One connection to the bridge; thread-safe sends, a background receive loop.</summary>
    public sealed class BridgeClient : IDisposable
    {
        readonly ClientWebSocket ws = new ClientWebSocket();
        readonly SemaphoreSlim sendLock = new SemaphoreSlim(1, 1);
        readonly CancellationTokenSource cts = new CancellationTokenSource();
        readonly object stateLock = new object();
        string lastState;
        public string Welcome { get; private set; }
        public string LastError { get; private set; }
        /// <summary>The last scene_ack: the scene is live (docs/bridge.md, item 9); null before.</summary>
        public string LastSceneAck { get; private set; }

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

        public static async Task<BridgeClient> Connect(string address, double rate = 90, double heartbeat = 0.25,
                                                       string token = null)
        {
            var c = new BridgeClient();
            await c.ws.ConnectAsync(new Uri(address), c.cts.Token);
            var hello = "{\"type\":\"hello\",\"version\":1,\"client\":\"csharp\",\"rate\":" + F(rate) +
                        ",\"heartbeat\":" + F(heartbeat) + (string.IsNullOrEmpty(token) ? "" : ",\"token\":" + Str(token)) + "}";
            await c.Send(hello);
            _ = Task.Run(c.ReceiveLoop);
            for (int i = 0; i < 500 && c.Welcome == null && c.LastError == null; i++) await Task.Delay(10);
            if (c.Welcome == null) throw new InvalidOperationException("bridge refused the hello: " + c.LastError);
            return c;
        }

        public async Task Send(string json)
        {
            var bytes = Encoding.UTF8.GetBytes(json);
            await sendLock.WaitAsync();
            try { await ws.SendAsync(new ArraySegment<byte>(bytes), WebSocketMessageType.Text, true, cts.Token); }
            finally { sendLock.Release(); }
        }

        async Task ReceiveLoop()
        {
            var buf = new byte[1 << 16];
            var sb = new StringBuilder();
            try
            {
                while (ws.State == WebSocketState.Open)
                {
                    var r = await ws.ReceiveAsync(new ArraySegment<byte>(buf), cts.Token);
                    if (r.MessageType == WebSocketMessageType.Close) break;
                    sb.Append(Encoding.UTF8.GetString(buf, 0, r.Count));
                    if (!r.EndOfMessage) continue;
                    var m = sb.ToString();
                    sb.Clear();
                    if (m.Contains("\"type\":\"state\"")) lock (stateLock) lastState = m;
                    else if (m.Contains("\"type\":\"welcome\"")) Welcome = m;
                    else if (m.Contains("\"type\":\"scene_ack\"")) LastSceneAck = m;
                    else if (m.Contains("\"type\":\"error\"")) LastError = m;
                }
            }
            catch (OperationCanceledException) { }
            catch (WebSocketException) { }
        }

        /// <summary>Object specs as JSON objects (see docs/bridge.md), e.g. a kinematic box.</summary>
        public Task SendScene(params string[] objects) =>
            Send("{\"type\":\"scene\",\"objects\":[" + string.Join(",", objects) + "]}");

        public static string Box(string id, string motion, double[] centre, double[] halfExtents, double stiffness = 500) =>
            "{\"id\":" + Str(id) + ",\"type\":\"box\",\"motion\":" + Str(motion) + ",\"centre\":" + Arr(centre) +
            ",\"half_extents\":" + Arr(halfExtents) + ",\"stiffness\":" + F(stiffness) + "}";

        public static string Plane(string id) => "{\"id\":" + Str(id) + ",\"type\":\"plane\"}";

        /// <summary>Pose x, y, z [m], qw, qx, qy, qz and twist vx, vy, vz [m/s], wx, wy, wz [rad/s], bridge frame.</summary>
        public Task SendPose(string id, double[] pose, double[] twist, double t) =>
            Send("{\"type\":\"pose\",\"t\":" + F(t) + ",\"objects\":[{\"id\":" + Str(id) + ",\"pose\":" + Arr(pose) +
                 (twist != null ? ",\"velocity\":" + Arr(twist) : "") + "}]}");

        /// <summary>Finger poses in the tracker frame (the simulated device's tracker).</summary>
        public Task SendFinger(double[] pose) => Send("{\"type\":\"fingers\",\"fingers\":[" + Arr(pose) + "]}");

        public Task Heartbeat() => Send("{\"type\":\"heartbeat\"}");

        /// <summary>The commanded wrench on the finger, device frame (Fx, Fy, Fz [N], Mz [N m]) of the latest state.</summary>
        public double[] Wrench()
        {
            string s;
            lock (stateLock) s = lastState;
            return s == null ? null : Numbers(s, "wrench", 4);
        }

        static string Arr(double[] v)
        {
            var parts = new string[v.Length];
            for (int i = 0; i < v.Length; i++) parts[i] = F(v[i]);
            return "[" + string.Join(",", parts) + "]";
        }

        // the numbers of "key":[...] in a state message (a real application would use a JSON library)
        static double[] Numbers(string json, string key, int n)
        {
            int i = json.IndexOf("\"" + key + "\":[", StringComparison.Ordinal);
            if (i < 0) return null;
            i += key.Length + 4;
            int j = json.IndexOf(']', i);
            var parts = json.Substring(i, j - i).Split(',');
            if (parts.Length < n) return null;
            var v = new double[n];
            for (int k = 0; k < n; k++)
                v[k] = parts[k] == "null" ? 0.0 : double.Parse(parts[k], CultureInfo.InvariantCulture);
            return v;
        }

        public static double[] ToBridge(double x, double y, double z) => new[] { x, z, y };

        /// <summary>Say bye and close, without blocking the caller (Unity's main thread must not wait on the
        /// network): await it where you can; the bye goes out before the close.</summary>
        public async Task CloseAsync()
        {
            try
            {
                using (var timeout = new CancellationTokenSource(1000))
                {
                    await Send("{\"type\":\"bye\"}");
                    await ws.CloseOutputAsync(WebSocketCloseStatus.NormalClosure, "bye", timeout.Token);
                }
            }
            catch (Exception) { }  // already closed: the server treats it as a disconnect and fades the force
            finally
            {
                cts.Cancel();
                ws.Dispose();
            }
        }

        /// <summary>Non-blocking: starts <see cref="CloseAsync"/> and returns at once.</summary>
        public void Dispose() => _ = CloseAsync();
    }

#if !UNITY_5_3_OR_NEWER
    static class Program
    {
        // console example: the same sequence as examples/bridge/bridge_client.c
        static int Main(string[] args) => Run(args).GetAwaiter().GetResult();

        static async Task<int> Run(string[] args)
        {
            var address = args.Length > 0 ? args[0] : "ws://127.0.0.1:8765";
            var c = await BridgeClient.Connect(address, token: Environment.GetEnvironmentVariable("OHD_BRIDGE_TOKEN"));
            try
            {
                await c.SendScene(BridgeClient.Plane("ground"),
                                  BridgeClient.Box("box", "kinematic", new[] { 0, 0, 0.01 }, new[] { 0.02, 0.02, 0.02 }));
                await c.SendFinger(new[] { 0, 0, 0.043, 1, 0, 0, 0.0 });
                var t0 = DateTime.UtcNow;
                double fzMax = 0;
                for (int k = 0; k < 135; k++)
                {
                    double t = (DateTime.UtcNow - t0).TotalSeconds, v = t < 1 ? 0.01 : 0.0;
                    await c.SendPose("box", new[] { 0, 0, 0.01 + 0.01 * Math.Min(t, 1.0), 1, 0, 0, 0 },
                                     new[] { 0, 0, v, 0, 0, 0 }, t);
                    var w = c.Wrench();
                    if (w != null)
                    {
                        fzMax = Math.Max(fzMax, w[2]);
                        if (k % 10 == 0)
                            Console.WriteLine(string.Format(CultureInfo.InvariantCulture,
                                "wrench Fx {0:F4} N  Fy {1:F4} N  Fz {2:F4} N  Mz {3:F5} N m", w[0], w[1], w[2], w[3]));
                    }
                    await Task.Delay(11);
                }
                Console.WriteLine(string.Format(CultureInfo.InvariantCulture, "max Fz {0:F4} N", fzMax));
                return fzMax > 0 ? 0 : 1;
            }
            finally { await c.CloseAsync(); }  // a console program awaits the bye before it exits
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
        BridgeClient client;
        UnityEngine.Vector3 lastPos;

        async void Start()
        {
            var t = string.IsNullOrEmpty(token) ? Environment.GetEnvironmentVariable("OHD_BRIDGE_TOKEN") : token;
            client = await BridgeClient.Connect(address, token: t);
            var p = transform.position;
            var s = transform.lossyScale * 0.5f;
            await client.SendScene(BridgeClient.Plane("ground"),
                BridgeClient.Box(name, "kinematic", BridgeClient.ToBridge(p.x, p.y, p.z), new double[] { s.x, s.z, s.y }));
            lastPos = p;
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
