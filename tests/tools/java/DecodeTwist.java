// Decodes a phomo.twist_t written by Python (the generated Java class from
// phomo_lcmtypes.jar, as lcm-spy would) and prints its fields, one per line.
import java.io.DataInputStream;
import java.nio.file.Files;
import java.nio.file.Paths;

public class DecodeTwist {
  public static void main(String[] args) throws Exception {
    byte[] b = Files.readAllBytes(Paths.get(args[0]));
    phomo.twist_t t = new phomo.twist_t(b);
    System.out.println("frame_id " + t.frame_id);
    System.out.println("instance " + t.instance);
    System.out.println("linear " + t.linear[0] + " " + t.linear[1] + " " + t.linear[2]);
    System.out.println("angular " + t.angular[0] + " " + t.angular[1] + " " + t.angular[2]);
    System.out.println("fingerprint " + Long.toHexString(phomo.twist_t.LCM_FINGERPRINT));
  }
}
